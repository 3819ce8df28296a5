"""Registration of ``coverage_opt/ViewpointInterp-v0`` with Gymnasium, made lazily.

``import coverage_opt`` calls :func:`install`: when gymnasium is already imported the
id is registered at once; otherwise an import hook registers it right after
gymnasium's own import finishes, so ``import coverage_opt, gymnasium;
gymnasium.make("coverage_opt/ViewpointInterp-v0")`` works in either order. Neither
gymnasium nor torch is imported by coverage_opt for this; the env module itself is
imported only by ``gymnasium.make`` (its entry point).
"""

from __future__ import annotations

import importlib.abc
import sys

__all__ = ["ENV_ID", "ENTRY_POINT", "register", "install"]

ENV_ID = "coverage_opt/ViewpointInterp-v0"
ENTRY_POINT = "coverage_opt.rl.env:ViewpointInterpEnv"


def register() -> None:
    """Register the env id with the imported gymnasium (idempotent)."""
    from gymnasium.envs.registration import register as gym_register
    from gymnasium.envs.registration import registry

    if ENV_ID not in registry:
        gym_register(id=ENV_ID, entry_point=ENTRY_POINT)


class _AfterGymnasium(importlib.abc.MetaPathFinder):
    """Finds nothing itself; wraps gymnasium's loader so that :func:`register` runs
    once gymnasium's import has finished."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname != "gymnasium":
            return None
        from importlib.machinery import PathFinder

        spec = PathFinder.find_spec(fullname, path)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        loader = spec.loader
        exec_module = loader.exec_module

        class _Loader(importlib.abc.Loader):
            def create_module(self, spec):
                return loader.create_module(spec)

            def exec_module(self, module):
                exec_module(module)
                try:
                    register()
                except Exception:  # pragma: no cover - never break gymnasium's import
                    pass

        spec.loader = _Loader()
        return spec


def install() -> None:
    """Register now if gymnasium is imported, else when it is (see the module notes)."""
    if "gymnasium" in sys.modules:
        try:
            register()
        except Exception:  # pragma: no cover - a broken gymnasium must not break us
            pass
        return
    if not any(isinstance(f, _AfterGymnasium) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterGymnasium())
