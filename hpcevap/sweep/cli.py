"""The ``hpcevap sweep`` subcommand (hooked into ``hpcevap.cli``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from hpcevap.errors import UserInputError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a parameter sweep (serial, or over MPI ranks under mpiexec/srun)",
        description="Run every instance of a sweep spec into DIR/runs/<id>; DIR/sweep.json is the manifest. "
        "Exit 0 all complete, 1 some failed, 2 bad input, 75 stopped early (run again to continue).",
    )
    p.add_argument("spec", type=Path, help="sweep spec TOML (configs/sweeps/)")
    p.add_argument("--out", type=Path, help="sweep directory (default: runs/sweeps/<spec name>)")
    p.add_argument(
        "--device", default="best", help="best (a GPU per node-local rank, else the CPU), cpu, cuda:N"
    )
    p.add_argument(
        "--ranks-per-gpu",
        type=int,
        default=1,
        metavar="K",
        help="K node-local ranks share each card (start CUDA MPS, docs/sweeps.md)",
    )
    p.add_argument(
        "--pack",
        type=int,
        default=1,
        metavar="K",
        help="each rank runs K instances at once, interleaved step by step, one CUDA stream each "
        "(several small scenes fill one card from one process; docs/sweeps.md)",
    )
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="list the instances, ids, estimated cost and (DIR holding a manifest) status; run nothing",
    )
    p.add_argument("--retry-failed", action="store_true", help="run failed instances again")
    p.add_argument("--force", action="store_true", help="continue in DIR although the spec changed")
    p.add_argument("--shard", metavar="I/N", help="take only shard I of N (a Slurm job array task)")
    p.add_argument("--no-aggregate", action="store_true", help="do not write DIR/sweep.nc at the end")
    p.add_argument("--quiet", action="store_true", help="no log on stdout (DIR/sweep.log has it)")


def cmd_sweep(args: argparse.Namespace) -> int:
    from hpcevap.sweep.runner import Options, dry_run, sweep
    from hpcevap.sweep.spec import load_spec, parse_shard

    if args.ranks_per_gpu < 1:
        raise UserInputError(f"--ranks-per-gpu must be a positive integer (got {args.ranks_per_gpu})")
    if args.pack < 1:
        raise UserInputError(f"--pack must be a positive integer (got {args.pack})")
    shard = parse_shard(args.shard) if args.shard is not None else None
    out = args.out if args.out is not None else Path("runs") / "sweeps" / load_spec(args.spec).name
    if args.dry_run:
        from hpcevap.parallel.rank import is_root

        if not is_root():
            return 0  # one listing under mpiexec
        return dry_run(args.spec, args.shard, out, force=args.force)
    opts = Options(
        spec=args.spec,
        out=out,
        device=args.device,
        ranks_per_gpu=args.ranks_per_gpu,
        retry_failed=args.retry_failed,
        force=args.force,
        shard=shard,
        pack=args.pack,
        aggregate=not args.no_aggregate,
        quiet=args.quiet,
    )
    return sweep(opts)
