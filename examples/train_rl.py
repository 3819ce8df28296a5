"""Train and evaluate the rl interpolator on the scenario protocol.

    python examples/train_rl.py train -o coverage_opt/data/rl_policy.npz   # the shipped policy
    python examples/train_rl.py train-paper -o paper.npz  # the paper's state and reward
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
                           recon_weight=args.recon_weight, stride=args.stride)
    wall = time.time() - t0
    command = ("python examples/train_rl.py train --seed {} --steps {} --hidden {} "
               "--recon-weight {} --stride {} -o {}".format(
                   args.seed, args.steps, " ".join(map(str, args.hidden)), args.recon_weight,
                   args.stride, args.output))
    meta = dict(pol.meta)
    meta["command"] = command
    meta["made_on"] = {"wall_time_s": wall, "python": platform.python_version(),
                       "machine": platform.machine(), "loadavg": _loadavg()}
    from coverage_opt.rl.policy import Policy

    Policy(pol.layers, pol.obs_shift, pol.obs_scale, meta).save(args.output)
    print(json.dumps({"policy": args.output, "wall_time_s": wall,
                      "validation": meta["training"]["validation"]}, indent=1))
    return 0


def cmd_train_paper(args) -> int:
    from coverage_opt.rl.training import train_paper_state

    t0 = time.time()
    pol = train_paper_state(seed=args.seed, steps=args.steps, state=args.state,
                            log_path=args.log, progress=args.progress)
    from coverage_opt.rl.policy import Policy

    meta = {**pol.meta, "command": f"python examples/train_rl.py train-paper --seed {args.seed} "
                                   f"--steps {args.steps} --state {args.state} -o {args.output}",
            "made_on": {"wall_time_s": time.time() - t0, "loadavg": _loadavg()}}
    Policy(pol.layers, pol.obs_shift, pol.obs_scale, meta).save(args.output)
    print(json.dumps({"policy": args.output, "wall_time_s": time.time() - t0,
                      "validation": meta["training"]["validation"]}, indent=1))
    return 0


def cmd_bench(args) -> int:
    """Per-decision cost of the rl policy: wall-clock and CPU time (the CPU time is
    what a decision costs on an idle core; wall time grows with the machine's load)."""
    import numpy as np

    from coverage_opt.interpolation.base import run_interpolation
    from coverage_opt.rl.interpolator import RLInterpolator
    from coverage_opt.rl.scenarios import make_scenarios

    sc = make_scenarios("test", seeds=[200, 201])
    walls, cpus = [], []
    for s in sc:
        interp = RLInterpolator(args.policy)
        act = interp.act

        def timed(frame, poses, act=act):
            c0 = time.process_time()
            a = act(frame, poses)
            cpus.append(time.process_time() - c0)
            return a

        interp.act = timed
        run = run_interpolation(interp, s.scene(), s.start, s.goal)
        walls.extend(run["step_time_s"])
    print(f"rl decisions: {len(walls)}; median wall {1e3 * np.median(walls):.3f} ms, mean CPU "
          f"{1e3 * np.mean(cpus):.3f} ms per step; load average {_loadavg()}")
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
        card["schema"] = "coverage-opt/rl-policy-card@1"
        card[f"{args.split}_table"] = res["table"]
        card[f"{args.split}_rows"] = [{k: v for k, v in r.items() if k != "step_times_s"}
                                      for r in res["rows"]]
        card[f"{args.split}_scenarios"] = [s.name for s in sc]
        card[f"{args.split}_table_markdown"] = text
        card[f"{args.split}_measured"] = {"loadavg": _loadavg(), "wall_time_s": time.time() - t0}
        from coverage_opt.files import atomic_write

        text = json.dumps(card, indent=1) + "\n"
        atomic_write(args.card, lambda fh: fh.write(text))
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train", help="train the shipped policy")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--steps", type=int, default=120_000)
    t.add_argument("--hidden", type=int, nargs="*", default=[64, 64])
    t.add_argument("--stride", type=int, default=2,
                   help="score the features on every STRIDE-th point (default 2)")
    t.add_argument("--recon-weight", type=float, default=3.0,
                   help="weight of the reconstructed fraction in the learner's reward")
    t.add_argument("-o", "--output", default="rl_policy.npz")
    t.add_argument("--log", help="JSON-lines training log")
    t.add_argument("--progress", action="store_true")
    t.set_defaults(func=cmd_train)
    p = sub.add_parser("train-paper", help="the paper's state and reward, same protocol")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=60_000)
    p.add_argument("--state", choices=["paper", "paper-time"], default="paper")
    p.add_argument("-o", "--output", default="rl_policy_paper.npz")
    p.add_argument("--log", help="JSON-lines training log")
    p.add_argument("--progress", action="store_true")
    p.set_defaults(func=cmd_train_paper)
    b = sub.add_parser("bench", help="per-step wall and CPU time of the rl policy")
    b.add_argument("--policy", help="rl policy (default: the shipped one)")
    b.set_defaults(func=cmd_bench)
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
