"""Command ``interpolators``: the interpolation methods, like ``solvers``."""

from __future__ import annotations


def register(sub) -> None:
    """Add the command ``interpolators``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers of ``coverage-opt`` (``add_subparsers()``).
    """
    p = sub.add_parser("interpolators",
                       help="list interpolation methods: available or why not, causal or not, "
                            "what they do")
    p.set_defaults(func=cmd_interpolators)


def cmd_interpolators(args) -> int:
    """``coverage-opt interpolators``: print the interpolation methods, available or not.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (no options).

    Returns
    -------
    int
        The exit status, 0.
    """
    from coverage_opt.interpolation.registry import interpolator_info

    rows = interpolator_info()
    avail = ["yes" if r["available"] else f"no: {r['why']}" for r in rows]
    width = max(len("available"), *(len(a) for a in avail))
    # causal: reads no frame after the current one (live planning takes only these)
    causal = ["yes" if r["causal"] else ("?" if r["causal"] is None else "no") for r in rows]
    print(f"{'name':<8} {'available':<{width}} {'causal':<6} description")
    for r, a, c in zip(rows, avail, causal, strict=True):
        print(f"{r['name']:<8} {a:<{width}} {c:<6} {r['description']}")
    return 0
