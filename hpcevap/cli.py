"""``hpcevap run | validate | info``. Bad input: one line on stderr, exit status 2, nothing written."""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

from hpcevap import __version__
from hpcevap.errors import SimulationDiverged, UserInputError
from hpcevap.parallel.rank import is_root

EXIT_USAGE = 2
EXIT_DIVERGED = 3


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, no usage dump
        raise UserInputError(f"{self.prog}: {message} (see --help)")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="hpcevap", description="Evaporation and condensation of SPH water coupled to an air grid."
    )
    p.add_argument("--version", action="version", version=f"hpcevap {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    run = sub.add_parser("run", help="run one scene", description="Run one scene and write RUN_DIR outputs.")
    run.add_argument("scene", type=Path, help="scene TOML file")
    run.add_argument("--device", default="best", help="cpu, cuda, cuda:N or best (default: best present)")
    run.add_argument("--steps", type=int, help="stop at this step number (absolute, also with --resume)")
    run.add_argument("--stop-time", type=float, help="stop at this simulated time [s]")
    run.add_argument("--out", type=Path, help="run directory (default: runs/<scene name>)")
    run.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scene value, e.g. --set air.cell_size_m=0.02 (repeatable)",
    )
    run.add_argument("--resume", action="store_true", help="continue from RUN_DIR/checkpoint.h5")
    run.add_argument(
        "--overwrite", action="store_true", help="replace the outputs of an earlier run in RUN_DIR"
    )
    run.add_argument("--quiet", action="store_true", help="no progress display and no run log on stdout")

    val = sub.add_parser("validate", help="check a scene", description="Check a scene; exit 0 if valid.")
    val.add_argument("scene", type=Path)
    val.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")

    sub.add_parser(
        "info", help="devices, versions, kernel cache", description="Devices, versions, kernel cache."
    )
    sub.add_parser("stress", help="stability map (hpcevap stress --help)", add_help=False)
    return p


def _check_positive(args: argparse.Namespace) -> None:
    if args.steps is not None and args.steps <= 0:
        raise UserInputError(f"--steps must be a positive integer (got {args.steps})")
    if args.stop_time is not None and not (args.stop_time > 0 and args.stop_time < float("inf")):
        raise UserInputError(
            f"--stop-time must be a positive finite number of seconds (got {args.stop_time})"
        )


def cmd_validate(args: argparse.Namespace) -> int:
    from hpcevap.config import load_scene

    scene = load_scene(args.scene, args.overrides)
    systems = [n for n in ("air", "liquid", "surface", "exchange") if getattr(scene.config, n) is not None]
    print(f"{args.scene}: valid scene {scene.config.name!r} with {', '.join(systems) or 'no systems'}")
    from hpcevap.estimate import estimate

    print("\n".join(estimate(scene).lines()))
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    import numpy
    import warp as wp
    import xarray

    from hpcevap.model import init_warp

    init_warp()
    print(f"hpcevap {__version__}")
    print(
        f"python {sys.version.split()[0]}, warp {wp.__version__}, numpy {numpy.__version__}, "
        f"xarray {xarray.__version__}"
    )
    for d in wp.get_devices():
        print(f"device {d.alias}: {d.name}")
    print(f"kernel cache: {wp.config.kernel_cache_dir}")
    return 0


def _prepare_out(out: Path, scene, *, resume: bool, overwrite: bool) -> None:
    """Refuse, before anything is written, what would damage an earlier run or cannot be resumed."""
    from hpcevap.output.checkpoint import CHECKPOINT_NAME, checkpoint_scene_hash

    if resume:
        path = out / CHECKPOINT_NAME
        if not path.is_file():
            raise UserInputError("--resume: no checkpoint.h5 in this run directory", file=str(out))
        if checkpoint_scene_hash(path) != scene.physics_sha256:
            raise UserInputError(
                "was written for another scene or other --set overrides (only [output] and the stop "
                "criteria may change on resume)",
                file=str(path),
                key="scene_sha256",
            )
        return
    if out.exists() and not out.is_dir():
        raise UserInputError("--out exists and is not a directory", file=str(out))
    earlier = [p for p in ("diagnostics.nc", CHECKPOINT_NAME) if (out / p).exists()]
    if earlier and not overwrite:
        raise UserInputError(
            f"--out already holds a run ({', '.join(earlier)}); "
            "allowed: --resume, --overwrite or another --out",
            file=str(out),
        )
    if earlier:
        for name in ("diagnostics.nc", CHECKPOINT_NAME, "fields.nc", "run.log"):
            (out / name).unlink(missing_ok=True)
        shutil.rmtree(out / "fields", ignore_errors=True)


def cmd_run(args: argparse.Namespace) -> int:
    from hpcevap.config import load_scene

    _check_positive(args)
    scene = load_scene(args.scene, args.overrides)
    from hpcevap.model import Model, resolve_device

    device = resolve_device(args.device)
    out = args.out if args.out is not None else Path("runs") / scene.config.name
    from hpcevap.estimate import check_fits, estimate

    est = estimate(scene, args.steps, args.stop_time)
    for warning in check_fits(est, device, file=str(args.scene), out=out):  # refuses before allocating
        if is_root():
            print(f"hpcevap: {warning}", file=sys.stderr)
    _prepare_out(out, scene, resume=args.resume, overwrite=args.overwrite)
    talk = is_root() and not args.quiet
    t0 = time.perf_counter()
    model = Model.from_scene(scene, device)  # set-up checks fail here, before anything is written
    setup_s = time.perf_counter() - t0
    from hpcevap.estimate import fixed_dt_warning

    if (dt_warning := fixed_dt_warning(model)) is not None and is_root():
        print(f"hpcevap: {dt_warning}", file=sys.stderr)
    out.mkdir(parents=True, exist_ok=True)
    from hpcevap.simulation import EXIT_INCOMPLETE, Simulation

    with open(out / "run.log", "a", encoding="utf-8") as logfile:
        tee = _Tee(logfile, sys.stdout if talk else None)
        tee.write(f"hpcevap {__version__}: scene {scene.config.name!r} ({args.scene}) on {model.device}\n")
        tee.write(f"systems: {', '.join(s.name for s in model.systems) or 'none'}\n")
        tee.write(f"phases: {' -> '.join(model.phases) or 'none'}\n")
        tee.write(f"set-up took {setup_s:.2f} s; output in {out}\n")
        tee.write("".join(f"{line}\n" for line in est.lines()))
        sim = Simulation(
            model,
            out,
            stop_step=args.steps,
            stop_time=args.stop_time,
            progress=talk and sys.stderr.isatty(),
            log=tee,
        )
        if args.resume:
            sim.resume()
            tee.write(f"resumed from step {sim.step_count}, t = {sim.time:.6g} s\n")
        t1 = time.perf_counter()
        result = sim.run()
        wall = time.perf_counter() - t1
        last = sim.records[-1]
        tee.write(
            f"{result.status}: {result.reason} at step {result.step}, t = {result.time:.6g} s, "
            f"{wall:.2f} s wall\n"
            f"water budget: total {last['total_water_mass']:.9e} kg, mass_error {last['mass_error']:.3e} kg\n"
            f"outputs: {out / 'diagnostics.nc'}, {out / 'checkpoint.h5'}\n"
        )
        return 0 if result.status == "complete" else EXIT_INCOMPLETE


class _Tee:
    def __init__(self, *streams) -> None:
        self.streams = [s for s in streams if s is not None]

    def write(self, text: str) -> None:
        for s in self.streams:
            s.write(text)
            s.flush()

    def flush(self) -> None:
        for s in self.streams:
            s.flush()


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["stress"]:  # its own options: hpcevap/validation/stress.py
        from hpcevap.validation.stress import main as stress_main

        return stress_main(argv[1:])
    try:
        args = _parser().parse_args(argv)
        return {"run": cmd_run, "validate": cmd_validate, "info": cmd_info}[args.command](args)
    except UserInputError as exc:
        print(f"hpcevap: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except SimulationDiverged as exc:
        print(f"hpcevap: diverged: {exc}", file=sys.stderr)
        return EXIT_DIVERGED
    except KeyboardInterrupt:
        print("hpcevap: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
