"""Train and evaluate the rl interpolator on the scenario protocol.

    python examples/train_rl.py train -o coverage_opt/data/rl_policy.npz   # the shipped policy
    python examples/train_rl.py evaluate                  # every method on the 30 test scenarios
    python examples/train_rl.py evaluate --policy P.npz --card coverage_opt/data/rl_policy.json

``train`` runs :func:`coverage_opt.rl.training.train_generalist` (training scenarios
only; choices on the validation scenarios only). ``evaluate`` runs every method
(st, sd, sv, rh, graph, rl) on the test scenarios of :mod:`coverage_opt.rl.scenarios`
(15 scene seeds x 2 scene families, never used for any choice) and prints, per
method, the mean and worst ratio to st of mean VR and of aggregate reconstructed
points, the goal-reached rate and the median step time. Solved goals are cached
(``$COVERAGE_OPT_CACHE``, default a folder in the temporary directory).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time


def cmd_train(args) -> int:
    from coverage_opt.rl.training import train_generalist

    t0 = time.time()
    pol = train_generalist(seed=args.seed, steps=args.steps, hidden=tuple(args.hidden),
                           log_path=args.log, progress=args.progress,
                           recon_weight=args.recon_weight)
    wall = time.time() - t0
    command = ("python examples/train_rl.py train --seed {} --steps {} --hidden {} "
               "--recon-weight {} -o {}".format(
                   args.seed, args.steps, " ".join(map(str, args.hidden)), args.recon_weight,
                   args.output))
    meta = dict(pol.meta)
    meta["command"] = command
    meta["made_on"] = {"wall_time_s": wall, "python": platform.python_version(),
                       "machine": platform.machine(), "loadavg": _loadavg()}
    from coverage_opt.rl.policy import Policy

    Policy(pol.layers, pol.obs_shift, pol.obs_scale, meta).save(args.output)
    print(json.dumps({"policy": args.output, "wall_time_s": wall,
                      "validation": meta["training"]["validation"]}, indent=1))
    return 0


def _loadavg():
    try:
        return os.getloadavg()
    except OSError:  # pragma: no cover
        return None


def cmd_evaluate(args) -> int:
    from coverage_opt.rl.evaluation import METHODS, evaluate_methods, format_table
    from coverage_opt.rl.scenarios import make_scenarios

    seeds = None if args.seeds is None else [int(s) for s in args.seeds.split(",")]
    sc = make_scenarios(args.split, seeds=seeds)
    methods = args.methods.split(",") if args.methods else list(METHODS)
    t0 = time.time()
    res = evaluate_methods(sc, methods, policy=args.policy, progress=args.progress)
    text = format_table(res["table"])
    print(f"{len(sc)} {args.split} scenarios, {time.time() - t0:.0f} s, load average "
          f"{_loadavg()}")
    print(text)
    if args.json:
        from coverage_opt.io import write_json

        write_json(args.json, {"table": res["table"],
                               "rows": [{k: v for k, v in r.items() if k != "step_times_s"}
                                        for r in res["rows"]]})
    if args.card:
        from pathlib import Path

        card = json.loads(Path(args.card).read_text()) if Path(args.card).is_file() else {}
        card[f"{args.split}_table"] = res["table"]
        card[f"{args.split}_scenarios"] = [s.name for s in sc]
        card[f"{args.split}_table_markdown"] = text
        card[f"{args.split}_measured"] = {"loadavg": _loadavg(), "wall_time_s": time.time() - t0}
        Path(args.card).write_text(json.dumps(card, indent=1) + "\n")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train", help="train the shipped policy")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--steps", type=int, default=120_000)
    t.add_argument("--hidden", type=int, nargs="*", default=[64, 64])
    t.add_argument("--recon-weight", type=float, default=2.0,
                   help="weight of the reconstructed fraction in the learner's reward")
    t.add_argument("-o", "--output", default="rl_policy.npz")
    t.add_argument("--log", help="JSON-lines training log")
    t.add_argument("--progress", action="store_true")
    t.set_defaults(func=cmd_train)
    e = sub.add_parser("evaluate", help="every method on a split's scenarios")
    e.add_argument("--policy", help="rl policy (default: the shipped one)")
    e.add_argument("--split", default="test", choices=["test", "validation", "train"])
    e.add_argument("--seeds", help="scene seeds of the split (default: all)")
    e.add_argument("--methods", help="comma-separated (default: st,sd,sv,rh,graph,rl)")
    e.add_argument("--json", help="write the table and rows here")
    e.add_argument("--card", help="add the table to this policy card (JSON)")
    e.add_argument("--progress", action="store_true")
    e.set_defaults(func=cmd_evaluate)
    args = ap.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
