"""The effects a scene can name; each module of this package defines one (see ``base``)."""

import importlib
import pkgutil

from .base import Effect, KernelArgs, Operation, effect_from_dict, effect_types

for _m in pkgutil.iter_modules(__path__):
    importlib.import_module(f"{__name__}.{_m.name}")

globals().update(effect_types())
__all__ = ["Effect", "KernelArgs", "Operation", "effect_from_dict", "effect_types",
           *sorted(effect_types())]
