"""``hpcevap run | validate | info | bench | sweep | render``. Bad input: one line on stderr, exit status 2,
nothing written.

Exit statuses (docs/run-safety.md): 0 complete, 2 bad input or run directory in use, 3 diverged,
74 a write failed, 75 stopped early (resume, or start again if nothing was written), 130 SIGINT.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Generator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hpcevap import __version__
from hpcevap.errors import (
    EXIT_DIVERGED,
    EXIT_INCOMPLETE,
    EXIT_USAGE,
    EXIT_WRITE_FAILED,
    OutputWriteError,
    SimulationDiverged,
    UserInputError,
)
from hpcevap.parallel.rank import is_root

_MODULE_COMMANDS: dict = {}
"""Subcommands whose module builds its own parser and returns the command (``bench``)."""

if TYPE_CHECKING:
    from hpcevap.config import LoadedScene
    from hpcevap.simulation import RunResult, Simulation


class OneLineParser(argparse.ArgumentParser):
    """argparse whose usage errors are a UserInputError: one line, exit 2, as every bad input."""

    def error(self, message: str) -> None:  # one line, no usage dump
        raise UserInputError(f"{self.prog}: {message} (see --help)")


def _parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog="hpcevap", description="Evaporation and condensation of SPH water coupled to an air grid."
    )
    p.add_argument("--version", action="version", version=f"hpcevap {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=OneLineParser)

    run = sub.add_parser("run", help="run one scene", description="Run one scene and write RUN_DIR outputs.")
    run.add_argument("scene", type=Path, help="scene TOML file")
    run.add_argument("--device", default="best", help="cpu, cuda, cuda:N or best (default: best present)")
    run.add_argument("--steps", type=int, help="stop at this step number (absolute, also with --resume)")
    run.add_argument("--stop-time", type=float, help="stop at this simulated time [s]")
    run.add_argument(
        "--out", type=Path, help="run directory (default: runs/<scene name>-<physics hash, 8 hex>)"
    )
    run.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scene value, e.g. --set air.cell_size_m=0.02 (repeatable)",
    )
    earlier = run.add_mutually_exclusive_group()  # continue it or replace it, not both
    earlier.add_argument("--resume", action="store_true", help="continue from RUN_DIR/checkpoint.h5")
    earlier.add_argument(
        "--overwrite", action="store_true", help="replace the outputs of an earlier run in RUN_DIR"
    )
    run.add_argument("--quiet", action="store_true", help="no progress display and no run log on stdout")

    val = sub.add_parser(
        "validate",
        help="check a scene",
        description="Check a scene as `hpcevap run` does before its first step (the schema, the memory "
        "estimate against --device, nozzles, rigids and liquid blocks against the grid and the domain); "
        "exit 0 if valid.",
    )
    val.add_argument("scene", type=Path)
    val.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    val.add_argument(
        "--device", default="best", help="the device the memory estimate must fit (default: best present)"
    )

    from hpcevap.sweep.cli import add_parser as add_sweep

    add_sweep(sub)
    from hpcevap.benchmark import add_parser as add_bench

    _MODULE_COMMANDS["bench"] = add_bench(sub)
    sub.add_parser(
        "info", help="devices, versions, kernel cache", description="Devices, versions, kernel cache."
    )
    from hpcevap.render.command import add_parser as add_render_parser

    add_render_parser(sub)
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
    """What ``run`` refuses before its first step, refused here too (the same check functions), without
    building the model: no kernel is compiled and no array allocated on a GPU."""
    from hpcevap.config import load_scene
    from hpcevap.estimate import check_fits, estimate
    from hpcevap.model import resolve_device

    scene = load_scene(args.scene, args.overrides)
    device = resolve_device(args.device)
    est = estimate(scene)
    warnings = check_fits(est, device, file=str(args.scene))  # before the checks below build any lattice
    warnings += check_setup(scene)
    for warning in warnings:
        print(f"hpcevap: {warning}", file=sys.stderr)
    systems = [n for n in ("air", "liquid", "surface", "exchange") if getattr(scene.config, n) is not None]
    print(f"{args.scene}: valid scene {scene.config.name!r} with {', '.join(systems) or 'no systems'}")
    print("\n".join(est.lines()))
    return 0


def check_setup(scene: LoadedScene) -> list[str]:
    """The set-up checks of ``Model.from_scene`` (rigids inside the domain, the liquid's initial particles,
    nozzles on the grid), run through the functions set-up calls, on the host: the rigids are sampled into
    CPU arrays, the liquid blocks and the face types are NumPy. A failure is the ``SceneError`` that
    ``run`` raises, naming the scene file. Returns the warnings of ``setup_warnings`` that need no model
    (the liquid's particle count; the stable-dt warning needs the built systems)."""
    from hpcevap.errors import naming_scene_file
    from hpcevap.estimate import sparse_liquid_warning

    cfg = scene.config
    warnings: list[str] = []
    with naming_scene_file(scene.path):
        if cfg.rigid:
            from hpcevap.geometry.rigids import sample_rigids
            from hpcevap.launch import KernelLauncher

            sample_rigids(scene, KernelLauncher("cpu"))
        if cfg.liquid is not None:
            from hpcevap.liquid.initial import initial_particles

            x0 = initial_particles(scene, cfg.liquid, cfg.liquid.support_radius_m).x
            sparse = sparse_liquid_warning(len(x0), cfg.liquid.particle_spacing_m)
            warnings += [] if sparse is None else [sparse]
        if cfg.air is not None:
            from hpcevap.air.grid import GridGeometry, face_types

            geom = GridGeometry.from_domain(cfg.domain.origin_m, cfg.domain.size_m, cfg.air.cell_size_m)
            face_types(geom, cfg.air)
    return warnings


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


def default_out(scene) -> Path:
    """``runs/<name>-<hash>``: the physics hash covers every --set that changes the run, so a job array
    that forgets --out gets one directory per scene variant, and a resume with a later stop finds it."""
    return Path("runs") / f"{scene.config.name}-{scene.physics_sha256[:8]}"


def _prepare_out(rundir, scene, *, resume: bool, overwrite: bool) -> None:
    """Refuse, before anything is written, what would damage an earlier run or cannot be resumed; move
    aside (until the first record of this run is written) what an earlier run left."""
    from hpcevap.output.checkpoint import CHECKPOINT_NAME, checkpoint_scene_hash
    from hpcevap.output.rundir import RUN_FILES

    out = rundir.path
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
    earlier = rundir.holds_run()
    if earlier and not overwrite:
        raise UserInputError(
            f"--out already holds a run ({', '.join(earlier)}); "
            "allowed: --resume, --overwrite or another --out",
            file=str(out),
        )
    if any((out / name).exists() for name in RUN_FILES):
        rundir.move_aside()


class SetupInterrupted(BaseException):
    """SIGTERM before the run loop: nothing to checkpoint (a BaseException, so no library swallows it)."""


class _EarlySignals:
    """SIGTERM and SIGUSR1 from the first instruction of ``main``: until the Simulation exists, SIGTERM
    stops with exit 75 and SIGUSR1 is remembered for the first step; from then on both go to the
    Simulation (which acts on them after its next step), so none falls between two handlers."""

    SIGNALS = (signal.SIGTERM, signal.SIGUSR1)

    def __init__(self) -> None:
        self.usr1 = False
        self.setup = True
        self.sim = None
        self.previous = {}
        if threading.current_thread() is threading.main_thread():  # Python handles signals only there
            self.previous = {s: signal.signal(s, self._handle) for s in self.SIGNALS}

    def forward_to(self, sim) -> None:
        self.sim = sim
        if self.usr1:
            sim.notice_signal(signal.SIGUSR1)

    def _handle(self, signum: int, frame: object) -> None:
        if self.sim is not None:
            self.sim.notice_signal(signum)
        elif signum == signal.SIGUSR1:
            self.usr1 = True
        elif self.setup:
            self.setup = False  # once: the exit that follows is not interrupted again
            raise SetupInterrupted

    def restore(self) -> None:
        for s, handler in self.previous.items():
            signal.signal(s, handler)


def cmd_run(args: argparse.Namespace, early: _EarlySignals | None = None) -> int:
    from hpcevap.config import load_scene
    from hpcevap.output.rundir import RunDirectory

    _check_positive(args)
    scene = load_scene(args.scene, args.overrides)
    from hpcevap.model import resolve_device

    device = resolve_device(args.device)
    out = args.out if args.out is not None else default_out(scene)
    from hpcevap.estimate import check_fits, estimate

    est = estimate(scene, args.steps, args.stop_time)
    for warning in check_fits(est, device, file=str(args.scene), out=out):  # refuses before allocating
        if is_root():
            print(f"hpcevap: {warning}", file=sys.stderr)
    rundir = RunDirectory.acquire(out)  # locked before anything is written, released however this ends
    try:
        _prepare_out(rundir, scene, resume=args.resume, overwrite=args.overwrite)
        result = execute_run(
            scene, out, device, resume=args.resume, stop_step=args.steps, stop_time=args.stop_time,
            talk=is_root() and not args.quiet, source=args.scene, on_first_record=rundir.commit,
            on_simulation=early.forward_to if early is not None else None,
        )  # fmt: skip
        return 0 if result.status == "complete" else EXIT_INCOMPLETE
    finally:
        rundir.close()


def execute_run(scene: LoadedScene, out: Path, device: str, **options: Any) -> RunResult:
    """Build and run one loaded scene into ``out`` (locked and checked by the caller), in this process: what
    ``hpcevap run`` and each instance of ``hpcevap sweep`` do. Returns the ``RunResult``; a divergence
    raises ``SimulationDiverged`` after ``diagnostics.nc`` says failed. The keywords are
    ``execute_run_steps``'s."""
    from hpcevap.simulation import run_to_end

    return run_to_end(execute_run_steps(scene, out, device, **options))


def execute_run_steps(
    scene: LoadedScene,
    out: Path,
    device: str,
    *,
    resume: bool = False,
    stop_step: int | None = None,
    stop_time: float | None = None,
    wall_time_limit: float | None = None,
    talk: bool = False,
    source: Path | str | None = None,
    attributes: dict | None = None,
    on_first_record: Callable[[], None] | None = None,
    on_simulation: Callable[[Simulation], None] | None = None,
    stop_requested: Callable[[], bool] | None = None,
    handle_signals: bool = True,
    label: str | None = None,
) -> Generator[None, None, RunResult]:
    """``execute_run`` as a generator that yields after every step (the set-up runs in the first ``next``),
    so that ``hpcevap sweep --pack`` can interleave several instances in one process. ``on_first_record``:
    called once the step-0 record is on disk; ``on_simulation``: given the Simulation before it runs (signal
    forwarding); ``stop_requested``: a SIGTERM the caller caught during the set-up, honoured as if it came
    during the run (checkpoint, interrupted); ``handle_signals`` False: the caller forwards SIGTERM to the
    Simulation itself (``notice_signal``); ``label``: the set-up warnings on stderr name it (a sweep's
    instance, on whichever rank runs it) instead of coming from rank 0 only."""
    from hpcevap.model import Model

    t0 = time.perf_counter()
    model = Model.from_scene(scene, device)  # set-up checks fail here, before anything is written
    setup_s = time.perf_counter() - t0
    from hpcevap.estimate import estimate, setup_warnings
    from hpcevap.simulation import Simulation

    warnings = setup_warnings(model)
    for warning in warnings if is_root() or label is not None else []:
        print(f"hpcevap: {label + ': ' if label else ''}{warning}", file=sys.stderr)

    tee = _Tee(sys.stdout if talk else None)
    try:
        sim = Simulation(
            model,
            out,
            stop_step=stop_step,
            stop_time=stop_time,
            wall_time_limit=wall_time_limit,
            progress=talk and sys.stderr.isatty(),
            log=tee,
            on_first_record=on_first_record,
            attributes=attributes,
        )
        if on_simulation is not None:
            on_simulation(sim)
        if resume:  # verifies the checkpoint before any line: a refusal is the one line, run.log as it was
            sim.resume()
        where = source or scene.path
        tee.write(f"hpcevap {__version__}: scene {scene.config.name!r} ({where}) on {model.device}\n")
        tee.write(f"systems: {', '.join(s.name for s in model.systems) or 'none'}\n")
        tee.write(f"phases: {' -> '.join(model.phases) or 'none'}\n")
        tee.write(f"set-up took {setup_s:.2f} s; output in {out}\n")
        tee.write("".join(f"{warning}\n" for warning in warnings))
        tee.write("".join(f"{line}\n" for line in estimate(scene, stop_step, stop_time).lines()))
        tee.attach(out / "run.log")
        if resume:
            tee.write(f"resumed from step {sim.step_count}, t = {sim.time:.6g} s\n")
        if stop_requested is not None and stop_requested():
            sim.notice_signal(signal.SIGTERM)
        t1 = time.perf_counter()
        try:
            result = yield from sim.iterate(handle_signals=handle_signals)
        except OutputWriteError as exc:
            tee.write(f"failed: {exc}\n")
            raise
        wall = time.perf_counter() - t1
        last = sim.records[-1]
        tee.write(
            f"{result.status}: {result.reason} at step {result.step}, t = {result.time:.6g} s, "
            f"{wall:.2f} s wall\n"
            f"water budget: total {last['total_water_mass']:.9e} kg, "
            f"mass_error {last['mass_error']:.3e} kg\n"
            f"outputs: {', '.join(written_outputs(out))}\n"
        )
        return result
    finally:
        tee.close()


def written_outputs(out: Path) -> list[str]:
    """The run outputs present in ``out``, folders with a trailing slash (the ``outputs:`` line)."""
    from hpcevap.output.rundir import RUN_OUTPUTS

    paths = [out / name for name in RUN_OUTPUTS]
    return [f"{p}{os.sep if p.is_dir() else ''}" for p in paths if p.exists()]


def _silence_stdout() -> None:
    """Point fd 1 at /dev/null, so that what is still buffered for a closed pipe goes nowhere quietly
    (instead of a BrokenPipeError at interpreter exit)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass


class _Tee:
    """run.log and, unless --quiet, stdout. Neither can fail the run: a closed stdout (``| head -1``)
    is dropped, and a log the disk refuses stops (the error that matters is raised by the output writers).
    The log is written unbuffered, so nothing is left in a buffer to fail again at close. Until
    ``attach`` (after a resume has verified its checkpoint) the log lines wait in memory."""

    def __init__(self, stdout) -> None:
        self.fd: int | None = None
        self.pending: list[str] | None = []
        self.stdout = stdout

    def attach(self, log_path: Path) -> None:
        self.fd = os.open(log_path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_CLOEXEC, 0o666)
        text, self.pending = "".join(self.pending or []), None
        self._log(text)

    def _log(self, text: str) -> None:
        if self.fd is not None:
            try:
                data = memoryview(text.encode())
                while data:
                    data = data[os.write(self.fd, data) :]
            except OSError:
                os.close(self.fd)
                self.fd = None

    def write(self, text: str) -> None:
        if self.pending is not None:
            self.pending.append(text)
        else:
            self._log(text)
        if self.stdout is not None:
            try:
                self.stdout.write(text)
                self.stdout.flush()
            except (OSError, ValueError):  # BrokenPipeError, or a closed file
                self.stdout = None
                _silence_stdout()

    def flush(self) -> None:
        return None  # every write is already out

    def close(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


def main(argv: list[str] | None = None) -> int:
    early = _EarlySignals()  # first: a scheduler may signal at any moment, also during the imports
    try:
        return _main(argv, early)
    except SetupInterrupted:  # also one that came while an error below was being reported
        print("hpcevap: SIGTERM during set-up: nothing to resume; start the run again", file=sys.stderr)
        return EXIT_INCOMPLETE
    finally:
        early.restore()


def _main(argv: list[str] | None, early: _EarlySignals) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        if argv[:1] == ["stress"]:  # its own options: hpcevap/validation/stress.py
            from hpcevap.validation.stress import main as stress_main

            return stress_main(argv[1:])
        args = _parser().parse_args(argv)
        if args.command == "run":
            return cmd_run(args, early)
        from hpcevap.render.command import cmd_render
        from hpcevap.sweep.cli import cmd_sweep

        commands = {"validate": cmd_validate, "info": cmd_info, "render": cmd_render, "sweep": cmd_sweep}
        commands.update(_MODULE_COMMANDS)
        return commands[args.command](args)
    except UserInputError as exc:
        print(f"hpcevap: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except SimulationDiverged as exc:
        print(f"hpcevap: {exc.what}: {exc}", file=sys.stderr)
        return EXIT_DIVERGED
    except OutputWriteError as exc:
        print(f"hpcevap: error: {exc}", file=sys.stderr)
        return EXIT_WRITE_FAILED
    except BrokenPipeError:  # stdout closed by the reader (``| head``): what was asked is done
        _silence_stdout()
        return 0
    except OSError as exc:  # creating or locking the run directory, a folder the disk refuses
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"hpcevap: error: {where}cannot write: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_WRITE_FAILED
    except KeyboardInterrupt:
        print("hpcevap: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
