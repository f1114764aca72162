"""Modules imported on first use, so the layers that never touch an array (``esk check``, config, compile)
do not pay for them: ``from engine.lazy import np`` reads like ``import numpy as np``."""

from __future__ import annotations

import importlib
from types import ModuleType
from typing import Any


class LazyModule:
    """Stands for the module ``name``; the first attribute read imports it."""

    def __init__(self, name: str) -> None:
        self.__dict__["_name"] = name

    def __getattr__(self, attr: str) -> Any:
        """Called only for names not read before: each is kept, so the next read is a plain attribute."""
        module: ModuleType | None = self.__dict__.get("_module")
        if module is None:
            module = self.__dict__["_module"] = importlib.import_module(self.__dict__["_name"])
        value = self.__dict__[attr] = getattr(module, attr)
        return value

    def __repr__(self) -> str:
        return f"<lazy module {self.__dict__['_name']!r}>"


np: Any = LazyModule("numpy")
