"""The `datagen`, `train` and `eval-model` subcommands (wired into treetamp.cli by the lead).

Each add_*_parser(sub) adds a subcommand to an argparse subparsers object and sets
func=... returning an int exit status; bad input raises treetamp.errors.InputError.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from treetamp.cli_args import fraction, out_dir, seed
from treetamp.cli_args import positive_int as _positive
from treetamp.errors import InputError


PICK_FAMILIES = ("open", "blocked", "unreachable", "cluttered")


def add_datagen_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("datagen", help="generate scenes and label them with the real streams")
    p.add_argument("--families", nargs="+", default=None,
                   help="families to label: any of `treetamp generate`'s, 'stacked' (stacking scenes with "
                        "their tower part built: boxes on boxes), 'placed' (scenes that set boxes down, "
                        "part of the plan done), or 'all' for every one of them (default: the pick families "
                        f"{', '.join(PICK_FAMILIES)}; with --search-zeros, every family)")
    p.add_argument("--scenes", type=_positive, help="scenes per family (required unless --recheck-zeros)")
    p.add_argument("--seed", type=seed, help="scene seed: generate_scenes(family, N, seed) (required unless "
                   "--recheck-zeros)")
    p.add_argument("--label-seed", type=seed, default=0, help="seed of the labelling streams' generators")
    p.add_argument("--workers", type=_positive, default=2)
    p.add_argument("--dense-bases", type=_positive, default=None,
                   help="bases of the dense sweep before a 0 direction label (default: all 384)")
    p.add_argument("--dense-ik-tries", type=_positive, default=2, help="IK calls per dense-sweep base")
    p.add_argument("--out", required=True, type=out_dir, help="dataset folder (a re-run resumes it)")
    p.add_argument("--recheck-zeros", metavar="MODELS", default=None,
                   help="instead of labelling: give the 0 labels of the dataset in --out that the models in "
                        "MODELS score above --recheck-threshold the full dense sweep, in place")
    p.add_argument("--recheck-threshold", type=fraction, default=0.3)
    p.add_argument("--search-zeros", metavar="SEEDS", type=_positive, default=None,
                   help="instead of labelling: give every 0 label of the dataset in --out not yet searched "
                        "SEEDS uniform ring bases, 3 IK calls each (no model chooses which; in place; "
                        "with --families, only their scenes, in that order)")
    p.add_argument("--guide-zeros", metavar="MODELS", default=None,
                   help="instead of labelling: give every 0 label of the dataset in --out not yet guided IK "
                        "from the bases the base network in MODELS scores best of --guide-seeds ring seeds "
                        "(in place; for training sets, fast)")
    p.add_argument("--guide-seeds", type=_positive, default=2000)
    p.add_argument("--guide-proposals", type=_positive, default=3, help="free bases tried per guided 0 label")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_datagen)
    return p


def _datagen(args) -> int:
    from treetamp.heuristics.datagen import datagen, families

    known = families()
    given = args.families is not None       # a search without --families covers every shard
    args.families = args.families or list(PICK_FAMILIES)
    if "all" in args.families:
        args.families = list(known)
    bad = [f for f in args.families if f not in known]
    if bad:
        raise InputError(f"unknown family {bad[0]!r} (one of {', '.join(known)}, or all)", "<command line>")
    args.families = list(dict.fromkeys(args.families))       # once each, in the order given
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out} exists and is not a folder", str(out))
    if args.recheck_zeros is not None:
        from treetamp.heuristics.recheck import recheck_zeros

        if not (out / "shards").is_dir():
            raise InputError(f"no dataset (shards/) in {out} to recheck", str(out))
        r = recheck_zeros(out, args.recheck_zeros, args.recheck_threshold, workers=args.workers, quiet=args.quiet)
        print(f"rechecked {r['zeros_checked']} zero labels in {r['scenes']} scenes of {out}: "
              f"{r['flipped_to_1']} were feasible ({r['elapsed_s']} s)")
        return 0
    if args.search_zeros is not None:
        from treetamp.heuristics.recheck import search_zeros

        if not (out / "shards").is_dir():
            raise InputError(f"no dataset (shards/) in {out} to search", str(out))
        r = search_zeros(out, args.search_zeros, workers=args.workers, quiet=args.quiet,
                         families=args.families if given else None)
        print(f"searched {r['zeros_checked']} zero labels in {r['scenes']} scenes of {out}: "
              f"{r['flipped_to_1']} were feasible ({r['elapsed_s']} s)")
        return 0
    if args.guide_zeros is not None:
        from treetamp.heuristics.recheck import guide_zeros

        if not (out / "shards").is_dir():
            raise InputError(f"no dataset (shards/) in {out} to guide", str(out))
        r = guide_zeros(out, args.guide_zeros, args.guide_seeds, args.guide_proposals, workers=args.workers,
                        quiet=args.quiet)
        print(f"guided {r['zeros_checked']} zero labels in {r['scenes']} scenes of {out}: "
              f"{r['flipped_to_1']} were feasible ({r['elapsed_s']} s)")
        return 0
    if args.scenes is None or args.seed is None:
        raise InputError("datagen needs --scenes and --seed (or --recheck-zeros MODELS)", "<command line>")
    m = datagen(args.families, args.scenes, args.seed, out, workers=args.workers, label_seed=args.label_seed,
                quiet=args.quiet, dense_bases=args.dense_bases,
                dense_ik_tries=args.dense_ik_tries)
    print(f"{m['shards']} labelled scenes in {out} ({m['scenes_labelled_this_run']} this run, "
          f"{m['elapsed_s']} s)")
    return 0


def add_train_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("train", help="train the direction and base networks (PyTorch, CPU)")
    p.add_argument("data", nargs="+", help="dataset folder(s) from `treetamp datagen`, trained on as one set")
    p.add_argument("--out", required=True, type=out_dir, help="folder for heuristics.npz and train_report.json")
    p.add_argument("--epochs", type=_positive, default=15, help="direction-network epochs")
    p.add_argument("--base-epochs", type=_positive, default=30, help="base-network epochs")
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--threads", type=_positive, default=2)
    p.set_defaults(func=_train)
    return p


def _train(args) -> int:
    from treetamp.heuristics.train import train

    data = [Path(d) for d in args.data]
    for d in data:
        if not (d / "shards").is_dir():
            raise InputError(f"{d} is not a dataset folder (no shards/ inside; run `treetamp datagen`)", str(d))
    train(data, args.out, epochs_dir=args.epochs, epochs_base=args.base_epochs, seed=args.seed,
          threads=args.threads, log=lambda m: print(m, file=sys.stderr, flush=True))
    return 0


def add_eval_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("eval-model", help="label scenes with the simulator and score the networks")
    p.add_argument("--scenes", required=True, nargs="+",
                   help="FAMILY, a folder of scenario files, a file, or a datagen folder; several are scored as one set")
    p.add_argument("--count", type=_positive, default=10, help="scenes of a FAMILY")
    p.add_argument("--seed", type=seed, default=2000, help="scene seed of a FAMILY (training used 1000)")
    p.add_argument("--models", default=None, help="folder with heuristics.npz (default: the shipped models)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_eval)
    return p


def _eval(args) -> int:
    from treetamp.heuristics.evaluate import family_table, load_for_eval, merge_labels, score
    from treetamp.heuristics.nn import Models

    models = Models.load(args.models)
    data = merge_labels([load_for_eval(s, args.count, args.seed, progress=not args.json) for s in args.scenes])
    res = score(models, data)
    if args.json:
        print(json.dumps(res))
    else:
        for k in ("grasp_direction", "base_position"):
            m = res[k]
            print(f"{k:16s} accuracy {m['accuracy']}  auroc {m['auroc']}  n {m['n']}")
        for line in family_table(res):
            print(line)
    return 0
