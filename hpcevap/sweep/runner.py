"""``hpcevap sweep``: plan (what is complete, resumable, failed), distribute, run each instance in-process.

Exit status (docs/sweeps.md): 0 every instance complete; 1 the sweep ran to its end but at least one
instance failed (the manifest names it and why); 2 bad input (spec, changed spec without --force, options);
75 stopped early (SIGTERM or an instance's wall-time limit) with checkpoints and a manifest: run the same
command again to continue.
"""

from __future__ import annotations

import gc
import json
import shutil
import signal
import sys
import time
from collections.abc import Callable, Generator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from hpcevap.errors import EXIT_INCOMPLETE, EXIT_USAGE, SimulationDiverged, UserInputError
from hpcevap.output.rundir import FileLock
from hpcevap.sweep.manifest import FORMAT, manifest_name, now, read_manifest, write_manifest
from hpcevap.sweep.mpi import Ranks, bind_device, device_identity
from hpcevap.sweep.spec import Instance, Stop, Sweep, parse_shard, resolve

if TYPE_CHECKING:
    from hpcevap.simulation import Simulation

EXIT_OK = 0
EXIT_SOME_FAILED = 1
INSTANCE_EXIT = {"diverged": 3, "setup": 2, "error": 1, "killed": 137, "interrupted": 75}
"""Per-instance ``exit_status`` in the manifest: what ``hpcevap run`` of that instance would have exited with
(137: the process running it died, found by the next invocation)."""

KILLED_LIMIT = 2
"""An instance whose process died while running it this many times is recorded failed (a host OOM kill or a
crash would otherwise take the whole sweep down on every requeue)."""


@dataclass
class Options:
    spec: Path
    out: Path
    device: str = "best"
    ranks_per_gpu: int = 1
    retry_failed: bool = False
    force: bool = False
    shard: tuple[int, int] | None = None
    pack: int = 1
    aggregate: bool = True
    quiet: bool = False


def run_dir(out: Path, iid: str) -> Path:
    return out / "runs" / iid


def instance_attributes(sweep: Sweep, inst: Instance) -> dict[str, Any]:
    """Global attributes of the instance's diagnostics.nc: its id and parameters (``sweep_param_<name>``),
    and the scene key each parameter sets (``sweep_axes``, JSON name -> key: the units of sweep.nc)."""
    attrs: dict[str, Any] = {
        "sweep_name": sweep.spec.name,
        "sweep_instance_id": inst.id,
        "sweep_instance_index": inst.index,
        "sweep_scene_sha256": inst.physics_sha256,
        "sweep_stop": json.dumps(sweep.spec.stop.model_dump(), sort_keys=True),
        "sweep_parameters": json.dumps(inst.parameters, sort_keys=True),
        "sweep_axes": json.dumps({a.label: a.key for a in sweep.spec.axis}),
        "sweep_overrides": "\n".join(inst.overrides),
    }
    for name, value in inst.parameters.items():
        attrs[f"sweep_param_{name}"] = value if isinstance(value, int | float | str) else json.dumps(value)
        if isinstance(value, bool):
            attrs[f"sweep_param_{name}"] = int(value)
    return attrs


def inspect(directory: Path, inst: Instance, stop: Stop) -> str:
    """``complete`` (diagnostics.nc complete, same scene and stop), ``passed`` (a run of this scene that
    went beyond ``stop``: a shortened stop cannot resume from it), ``resumable`` (a checkpoint of this
    scene), ``corrupt`` (a diagnostics.nc that does not open), or ``none``."""
    stop_json = json.dumps(stop.model_dump(), sort_keys=True)
    diag = directory / "diagnostics.nc"
    if diag.exists():
        try:
            import xarray as xr

            with xr.open_dataset(diag, decode_times=False) as ds:
                ds.load()
                attrs = dict(ds.attrs)
                last_step, last_time = int(ds["step"].values[-1]), float(ds["time"].values[-1])
        except Exception:
            return "corrupt"
        if attrs.get("sweep_scene_sha256") == inst.physics_sha256:
            if attrs.get("status") == "complete" and attrs.get("sweep_stop") == stop_json:
                return "complete"
            if (stop.steps is not None and last_step > stop.steps) or (
                stop.stop_time_s is not None and last_time > stop.stop_time_s
            ):
                return "passed"
    ckpt = directory / "checkpoint.h5"
    if ckpt.exists():
        from hpcevap.output.checkpoint import checkpoint_scene_hash

        try:
            if checkpoint_scene_hash(ckpt) == inst.physics_sha256:
                return "resumable"
        except Exception:
            return "none"
    return "none"


DEFINITION = ("id", "index", "parameters", "overrides", "scene_sha256", "estimated_cost")
"""Fields of a manifest entry that the spec defines: taken from the resolved instance on every invocation;
every other field of an earlier manifest's entry (its recorded state) is carried over as it is."""


def _entry(inst: Instance) -> dict[str, Any]:
    return {
        "id": inst.id,
        "index": inst.index,
        "parameters": inst.parameters,
        "overrides": list(inst.overrides),
        "scene_sha256": inst.physics_sha256,
        "estimated_cost": inst.cost,
        "status": "pending",
        "attempts": 0,
        "deaths": 0,
        "rank": None,
        "host": None,
        "device": None,
        "started": None,
        "ended": None,
        "wall_s": 0.0,
        "steps": None,
        "time_s": None,
        "exit_status": None,
        "reason": None,
    }


def plan(sweep: Sweep, opts: Options) -> tuple[dict[str, Any], list[tuple[str, str]]]:
    """Rank 0: the manifest to start from and the work list [(id, fresh | resume)], largest cost first."""
    out = opts.out  # sweep_lock has made it, a directory
    path = out / manifest_name(opts.shard)
    old = read_manifest(path)
    if old is not None and old.get("spec_sha256") != sweep.sha256 and not opts.force:
        raise UserInputError(
            f"was written for another version of the sweep (spec {old.get('spec')!r}); allowed: the same "
            "spec, --force (keeps the instances both share, drops the others from the manifest) "
            "or another --out",
            file=str(path),
            key="spec_sha256",
        )
    mine = sorted(sweep.instances, key=lambda i: (-i.cost, i.index))
    if opts.shard is not None:
        mine = mine[opts.shard[0] :: opts.shard[1]]
    entries_old = old["instances"] if old is not None else {}
    manifest: dict[str, Any] = {
        "format": FORMAT,
        "spec": str(sweep.path),
        "spec_name": sweep.spec.name,
        "spec_sha256": sweep.sha256,
        "shard": None if opts.shard is None else f"{opts.shard[0]}/{opts.shard[1]}",
        "parameters": sweep.parameter_names,
        "invocations": (old or {}).get("invocations", []),
        "instances": {},
    }
    work: list[tuple[str, str]] = []
    for inst in mine:
        entry = _entry(inst)
        prev = entries_old.get(inst.id)
        if prev is not None:  # every field it has recorded (started, ended, host, ... and any later one)
            entry.update({k: v for k, v in prev.items() if k not in DEFINITION})
        if entry["status"] == "running":  # the process that ran it died (no final state was reported)
            entry["deaths"] = int(entry.get("deaths") or 0) + 1
            if entry["deaths"] >= KILLED_LIMIT:
                entry.update(
                    status="failed",
                    exit_status=INSTANCE_EXIT["killed"],
                    reason=f"killed: the process running it died {entry['deaths']} times "
                    "(host out of memory or a crash? see its run.log)",
                )
        state = inspect(run_dir(out, inst.id), inst, sweep.spec.stop)
        if entry["status"] == "failed" and not opts.retry_failed:
            pass  # stays failed until --retry-failed
        elif state == "complete":
            if entry["status"] != "complete":
                entry.update(status="complete", exit_status=0, reason="complete on disk")
        else:
            action = "resume" if state == "resumable" else "fresh"
            if entry["status"] == "running":
                entry["reason"] = "its process ended while it ran; " + (
                    "resuming from its checkpoint" if action == "resume" else "running it again"
                )
            entry["status"] = "interrupted" if action == "resume" else "pending"
            if state == "passed":
                entry["reason"] = "ran past the spec's new [stop]; running it again"
            elif entry["status"] == "pending" and prev is not None and prev.get("status") == "complete":
                entry["reason"] = f"{state} on disk; running it again"
            work.append((inst.id, action))
        manifest["instances"][inst.id] = entry
    return manifest, work


class _Owner:
    """Rank 0's manifest and log: every state change rewrites DIR/sweep.json atomically and logs a line."""

    def __init__(self, path: Path, manifest: dict[str, Any], log: Path, echo: TextIO | None) -> None:
        self.path, self.manifest, self.echo = path, manifest, echo
        self.log = open(log, "a", encoding="utf-8")  # noqa: SIM115 (closed in close())
        self.ranks: dict[int, dict[str, Any]] = {}

    def __call__(self, update: dict[str, Any]) -> None:
        if update.get("event") == "rank":
            self.ranks[update["rank"]] = update
            self.line(
                f"rank {update['rank']} on {update['host']}: device {update['device']} ({update['identity']})"
            )
            return
        entry = self.manifest["instances"][update["id"]]
        update = dict(update)
        wall = update.pop("wall_add", 0.0)
        entry["attempts"] = int(entry.get("attempts") or 0) + update.pop("attempts_add", 0)
        entry.update(update)
        entry["wall_s"] = float(entry.get("wall_s") or 0.0) + wall
        write_manifest(self.path, self.manifest)
        params = ", ".join(f"{k}={v}" for k, v in entry["parameters"].items())
        tail = (
            f": {entry['reason']}" if entry["status"] in ("failed", "interrupted") and entry["reason"] else ""
        )
        wall_txt = f" in {wall:.1f} s" if wall else ""
        self.line(
            f"rank {entry['rank']} ({entry['host']}, {entry['device']}) {entry['status']} "
            f"{update['id']} [{params}]{wall_txt}{tail}"
        )

    def line(self, text: str) -> None:
        text = f"{now()} {text}\n"
        self.log.write(text)
        self.log.flush()
        if self.echo is not None:
            self.echo.write(text)
            self.echo.flush()

    def close(self) -> None:
        self.log.close()


REASON_LIMIT = 2000
"""Characters of an exception's one line kept in the manifest's ``reason``: the solver's one-line errors
(a physical bound with its counts, allowed limit and hint) run to a few hundred and end with where it
happened (``at step N, t = ... s``), so only a longer text is cut, in its middle, keeping both ends."""


def _one_line(exc: BaseException, limit: int = REASON_LIMIT) -> str:
    """The exception as one line; a text longer than ``limit`` loses its middle, never its end (the step and
    time of a divergence)."""
    text = " ".join(str(exc).split()) or exc.__class__.__name__
    if len(text) <= limit:
        return text
    cut = " [...] "
    tail = (limit - len(cut)) // 3
    head = limit - len(cut) - tail
    return text[:head] + cut + text[-tail:]


def instance_steps(
    sweep: Sweep,
    inst: Instance,
    out: Path,
    device: str,
    action: str,
    stop_requested: list[int] | None = None,
    on_simulation: Callable[[Simulation], None] | None = None,
    handle_signals: bool = True,
) -> Generator[None, None, dict[str, Any]]:
    """Run one instance in this process into DIR/runs/<id>, yielding after every step; never raises for the
    instance's own failure. Returns the manifest update of its end."""
    from hpcevap.cli import execute_run_steps
    from hpcevap.output.rundir import RunDirectory

    directory = run_dir(out, inst.id)
    if action == "fresh" and directory.exists():
        shutil.rmtree(directory)  # a missing, corrupt or foreign run: start clean (inside DIR only)
    stop = sweep.spec.stop
    t0 = time.perf_counter()
    steps = None
    rundir = None
    try:
        from hpcevap.estimate import check_fits, estimate

        # as `hpcevap run`: refused before anything is allocated (the kernel's OOM killer would take the
        # whole rank, and the other instances with it); a warning goes to the instance's stderr
        for warning in check_fits(estimate(inst.scene, stop.steps, stop.stop_time_s), device, file=inst.id):
            print(f"hpcevap: instance {inst.id}: {warning}", file=sys.stderr)  # as execute_run_steps's
        rundir = RunDirectory.acquire(directory)  # as `hpcevap run`: a second sweep into DIR cannot mix files
        result = yield from execute_run_steps(
            inst.scene,
            directory,
            device,
            resume=action == "resume",
            stop_requested=(lambda: bool(stop_requested)) if stop_requested is not None else None,
            stop_step=stop.steps,
            stop_time=stop.stop_time_s,
            wall_time_limit=stop.wall_time_limit_s,
            source=sweep.path,
            attributes=instance_attributes(sweep, inst),
            on_simulation=on_simulation,
            handle_signals=handle_signals,
            label=f"instance {inst.id}",
        )
        steps, sim_time = result.step, result.time
        if result.status == "complete":
            status, code, reason = "complete", 0, result.reason
        else:
            status, code, reason = "interrupted", INSTANCE_EXIT["interrupted"], result.reason
    except SimulationDiverged as exc:
        status, code, reason, sim_time = (
            "failed",
            INSTANCE_EXIT["diverged"],
            f"diverged: {_one_line(exc)}",
            None,
        )
    except UserInputError as exc:
        status, code, reason, sim_time = "failed", INSTANCE_EXIT["setup"], f"set-up: {_one_line(exc)}", None
    except MemoryError:
        status, code, reason, sim_time = "failed", INSTANCE_EXIT["error"], "out of host memory", None
    except Exception as exc:  # an instance that raises must not take the other instances down
        text = _one_line(exc)
        kind = "out of memory" if "out of memory" in text.lower() else exc.__class__.__name__
        status, code, reason, sim_time = "failed", INSTANCE_EXIT["error"], f"{kind}: {text}", None
    finally:
        if rundir is not None:
            rundir.close()
    wall = time.perf_counter() - t0
    gc.collect()  # the instance's device arrays and CUDA graphs go before the next instance's
    return {
        "id": inst.id,
        "status": status,
        "exit_status": code,
        "reason": reason,
        "steps": steps,
        "time_s": sim_time,
        "wall_add": wall,
        "ended": now(),
    }


def _compile_first(inst: Instance, device: str) -> None:
    """Node rank 0 compiles (or loads) every kernel module before the node's other ranks start, so they
    read Warp's kernel cache instead of all compiling the same modules at once. (Warp builds each module in
    a per-process directory and renames it into place, so a module first needed later is safe too.)"""
    import warp as wp

    from hpcevap.model import Model

    try:
        model = Model.from_scene(inst.scene, device)
        from hpcevap.coupled import SolverCoupled

        SolverCoupled(model)
        wp.force_load(device=device)
    except Exception:
        pass  # the instance itself will fail with its reason
    gc.collect()


def _report_running(ranks: Ranks, iid: str, device: str) -> None:
    ranks.report(
        {
            "id": iid,
            "status": "running",
            "rank": ranks.rank,
            "host": ranks.host,
            "device": device,
            "started": now(),
            "ended": None,
            "reason": None,
            "exit_status": None,
            "attempts_add": 1,
        }
    )


@dataclass
class _Slot:
    """One of the instances a rank runs at once: its step generator, CUDA stream (packs on a GPU) and
    Simulation (once its set-up has made it)."""

    iid: str
    steps: Generator[None, None, dict[str, Any]]
    stream: Any
    sims: list[Simulation]


def _run_instances(
    sw: Sweep,
    work: list[tuple[str, str]],
    by_id: dict[str, Instance],
    ranks: Ranks,
    out: Path,
    device: str,
    stop_requested: list[int],
    pack: int,
) -> None:
    """This rank's share of the work list: up to ``pack`` instances at once in this process, advanced one
    step each in turn, each new one taken from the shared counter when a slot frees (so the ranks stay
    dynamically balanced). With ``pack`` 1 an instance runs alone and handles SIGTERM/SIGUSR1 itself, as
    ``hpcevap run`` does. With more, each instance has its own CUDA stream on a GPU, so one instance's step
    graph runs on the card while the host launches the next one's: several small scenes fill one card from
    one process, without CUDA MPS. Each computes exactly what it computes alone (its own arrays and stream,
    the same launches in the same order); on the CPU the interleaving only changes the order of independent
    work. The pack's signals are this loop's: SIGTERM (``stop_requested``, set by ``sweep``) and SIGUSR1
    are forwarded to every running instance."""
    import warp as wp

    packed = pack > 1
    cuda = packed and wp.get_device(device).is_cuda
    checkpoint_requested: list[int] = []
    previous = signal.signal(signal.SIGUSR1, lambda s, f: checkpoint_requested.append(s)) if packed else None
    active: list[_Slot] = []
    exhausted = False
    forwarded = False
    try:
        while True:
            while not exhausted and not stop_requested and len(active) < pack:
                k = ranks.next_index()
                if k >= len(work):
                    exhausted = True
                    break
                iid, action = work[k]
                _report_running(ranks, iid, device)
                sims: list[Simulation] = []
                inst = by_id[iid]
                steps = instance_steps(
                    sw, inst, out, device, action, stop_requested, sims.append, handle_signals=not packed
                )
                active.append(_Slot(iid, steps, wp.Stream(device) if cuda else None, sims))
            if not active:
                return
            forward = []
            if stop_requested and not forwarded:  # Slurm's SIGTERM: every running instance checkpoints
                forwarded = True
                forward.append(signal.SIGTERM)
            if checkpoint_requested:
                forward.append(checkpoint_requested.pop())
                checkpoint_requested.clear()
            for signum in forward:
                for slot in active:
                    for sim in slot.sims:
                        sim.notice_signal(signum)
            for slot in list(active):
                try:
                    if slot.stream is None:
                        next(slot.steps)
                    else:
                        with wp.ScopedStream(slot.stream, sync_enter=False):
                            next(slot.steps)
                except StopIteration as end:
                    active.remove(slot)
                    if slot.stream is not None:
                        wp.synchronize_stream(slot.stream)
                    update = end.value
                    if update["status"] == "interrupted" and "SIGTERM" in (update["reason"] or ""):
                        stop_requested.append(signal.SIGTERM)  # an instance's own handler caught it
                    ranks.report(update)
    finally:
        if previous is not None:
            signal.signal(signal.SIGUSR1, previous)


def sweep_lock(out: Path, shard: tuple[int, int] | None) -> FileLock:
    """Rank 0 holds DIR/.<manifest>.lock for the whole sweep: a second invocation into DIR (a job submitted
    again while the first still runs) is refused instead of taking the running instances for dead. Each
    shard of a job array has its own manifest and lock."""
    if out.exists() and not out.is_dir():
        raise UserInputError("--out exists and is not a directory", file=str(out))
    out.mkdir(parents=True, exist_ok=True)
    return FileLock(
        out / f".{manifest_name(shard).removesuffix('.json')}.lock",
        busy="another sweep is running into this directory ({holder}); wait for it or choose another --out",
        file=str(out),
    ).acquire()


def sweep(opts: Options) -> int:
    ranks = Ranks()
    stop_requested: list[int] = []
    held: list[FileLock] = []
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: stop_requested.append(signum))
    try:
        return _sweep(opts, ranks, stop_requested, held)
    except UserInputError:
        raise  # raised on rank 0 only, after every rank agreed on it (the others return 2)
    except BaseException:
        if ranks.size > 1:  # one rank's unexpected error must end the job, not leave the others waiting
            import traceback

            traceback.print_exc()
            ranks.comm.Abort(1)
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)
        for lock in held:
            lock.release()


def _sweep(opts: Options, ranks: Ranks, stop_requested: list[int], held: list[FileLock]) -> int:
    """The sweep; rank 0 appends the sweep's lock to ``held`` (released by ``sweep``)."""
    error: str | None = None
    sw: Sweep | None = None
    try:
        sw = resolve(opts.spec)  # every rank resolves (deterministic, milliseconds per instance)
        if ranks.is_root:
            held.append(sweep_lock(opts.out, opts.shard))
        start = plan(sw, opts) if ranks.is_root else None
    except UserInputError as exc:
        error, start = str(exc), None
    error = ranks.bcast(error)
    if error is not None:
        if ranks.is_root:
            raise UserInputError(error)
        return EXIT_USAGE
    assert sw is not None
    manifest, work = ranks.bcast(start)
    out = opts.out
    device = bind_device(opts.device, ranks.node_rank, opts.ranks_per_gpu)
    identity = device_identity(device)
    owner: _Owner | None = None
    if ranks.is_root:
        out.mkdir(parents=True, exist_ok=True)
        owner = _Owner(
            out / manifest_name(opts.shard),
            manifest,
            out / manifest_name(opts.shard).replace(".json", ".log"),  # array tasks never share a log
            None if opts.quiet else sys.stdout,
        )
        manifest["invocations"].append(
            {"started": now(), "ranks": ranks.size, "pack": opts.pack, "ended": None, "exit_status": None}
        )
        write_manifest(owner.path, manifest)
        done = sum(1 for e in manifest["instances"].values() if e["status"] == "complete")
        failed = sum(1 for e in manifest["instances"].values() if e["status"] == "failed")
        owner.line(
            f"sweep {sw.spec.name!r} ({opts.spec}) into {out}: {len(manifest['instances'])} instances, "
            f"{done} complete, {failed} failed (kept), {len(work)} to run on {ranks.size} rank(s)"
            + (f", {opts.pack} at once per rank" if opts.pack > 1 else "")
        )
    ranks.listen(owner if owner is not None else (lambda u: None))
    ranks.report(
        {"event": "rank", "rank": ranks.rank, "host": ranks.host, "device": device, "identity": identity}
    )
    shares = ranks.allgather(identity)
    if ranks.is_root and device != "cpu":
        over = {i: shares.count(i) for i in set(shares) if shares.count(i) > opts.ranks_per_gpu}
        for ident, count in over.items():
            owner.line(
                f"warning: {count} ranks share {ident} (--ranks-per-gpu {opts.ranks_per_gpu}); "  # type: ignore[union-attr]
                "start CUDA MPS (docs/sweeps.md) or use fewer ranks per card"
            )
    if ranks.size > 1 and ranks.node_size > 1:
        if ranks.node_rank == 0 and work:
            _compile_first(next(i for i in sw.instances if i.id == work[0][0]), device)
        ranks.node_barrier()
    by_id = {i.id: i for i in sw.instances}
    ranks.start_counter()
    _run_instances(sw, work, by_id, ranks, out, device, stop_requested, opts.pack)
    ranks.finish()
    code = None
    if ranks.is_root:
        assert owner is not None
        states = [e["status"] for e in manifest["instances"].values()]
        if any(s in ("pending", "interrupted", "running") for s in states):
            code = EXIT_INCOMPLETE
        elif "failed" in states:
            code = EXIT_SOME_FAILED
        else:
            code = EXIT_OK
        manifest["invocations"][-1].update(ended=now(), exit_status=code)
        write_manifest(owner.path, manifest)
        counts = {
            s: states.count(s) for s in ("complete", "failed", "interrupted", "pending") if states.count(s)
        }
        owner.line(f"sweep {sw.spec.name!r}: {', '.join(f'{v} {k}' for k, v in counts.items())}; exit {code}")
        if code != EXIT_INCOMPLETE and opts.aggregate and opts.shard is None and "complete" in states:
            from postprocess.aggregate import aggregate

            try:
                target = aggregate(out)
                owner.line(f"aggregated the complete instances into {target}")
            except Exception as exc:  # the runs are safe on disk; python -m postprocess.aggregate DIR retries
                owner.line(
                    f"aggregation failed ({_one_line(exc)}); run: python -m postprocess.aggregate {out}"
                )
        owner.close()
    return int(ranks.bcast(code))


def dry_run(spec: Path, shard: str | None, out: Path | None = None, force: bool = False) -> int:
    """List the instances this invocation would take, largest estimated cost first. With ``out`` holding a
    manifest: each instance's status there, and one line saying whether the real run would be refused
    (the spec changed since the manifest was written; allowed with ``--force``)."""
    sw = resolve(spec)
    mine = sorted(sw.instances, key=lambda i: (-i.cost, i.index))
    part = parse_shard(shard) if shard is not None else None
    if part is not None:
        mine = mine[part[0] :: part[1]]
    total = sum(i.cost for i in mine)
    path = out / manifest_name(part) if out is not None else None
    old = read_manifest(path) if path is not None else None
    print(
        f"sweep {sw.spec.name!r} ({spec}): {len(mine)} of {len(sw.instances)} instances "
        f"({sw.spec.combine}), estimated cost {total:.3g} work units (cells+particles x steps)"
    )
    entries: dict[str, Any] = (old or {}).get("instances") or {}
    if old is not None and old.get("spec_sha256") != sw.sha256:
        shared = sum(1 for i in mine if i.id in entries)
        gone = sum(1 for i in entries if i not in {j.id for j in mine})
        change = (
            f"keeps the {shared} instance(s) both versions share, adds {len(mine) - shared} new one(s) and "
            f"drops {gone} from the manifest"
        )
        if force:
            print(f"{path}: written for another version of the sweep; with --force the real run {change}")
        else:
            print(
                f"{path}: written for another version of the sweep: the real run would be refused (exit 2) "
                f"without --force (which {change}) or another --out"
            )
    elif old is not None:
        print(f"{path}: the manifest of this sweep; the real run continues it")
    status = old is not None
    print(
        f"{'order':>5}  {'id':12}  {'index':>5}  {'est. cost':>10}  "
        + (f"{'status':11}  " if status else "")
        + "parameters"
    )
    reruns = 0
    for order, inst in enumerate(mine):
        params = ", ".join(f"{k}={v}" for k, v in inst.parameters.items())
        state = (entries.get(inst.id) or {}).get("status", "new") if status else ""
        if state == "complete" and inspect(run_dir(out, inst.id), inst, sw.spec.stop) != "complete":
            state, reruns = "rerun", reruns + 1  # type: ignore[arg-type]
        print(
            f"{order:5d}  {inst.id:12}  {inst.index:5d}  {inst.cost:10.3g}  "
            + (f"{state:11}  " if status else "")
            + params
        )
    if reruns:
        print(
            f"rerun: {reruns} instance(s) complete in the manifest but not on disk (missing, unreadable, or "
            "run to another stop); the real run runs them again"
        )
    return 0
