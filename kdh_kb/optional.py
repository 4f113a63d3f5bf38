"""Sections of optional keys: a frozen dataclass whose every key is ``T | None``, None meaning "not given".

A task section such as ``planner`` or ``optimizer`` is a set of optional keys whose defaults belong to the
code that uses them (the planner, ``optimize()``), not to the reader of the file.  :func:`optional_keys`
declares such a section once, key and type, and :func:`given_keys` tells what a file gave::

    >>> @optional_keys(grid=int, eps0=float)
    ... class Settings:
    ...     '''Two settings.'''
    >>> s = Settings(grid=11)
    >>> s.eps0 is None, given_keys(s)
    (True, {'grid': 11})
"""
from __future__ import annotations

import inspect
from dataclasses import dataclass, fields


def optional_keys(**keys):
    """A class decorator: the keys as fields ``name: T | None = None`` (first, in the given order), then the
    class's own fields, all in one frozen dataclass.

    Parameters
    ----------
    **keys : type
        The section's keys and the type of each given value.

    Returns
    -------
    callable
        The decorator: it takes the class and returns it as a frozen dataclass.
    """
    def decorate(cls):
        own = inspect.get_annotations(cls)
        cls.__annotations__ = {name: kind | None for name, kind in keys.items()} | own
        for name in keys:
            setattr(cls, name, None)
        return dataclass(frozen=True)(cls)

    return decorate


def given_keys(section) -> dict:
    """``{key: value}`` of the fields a section gives (not None), in field order.

    Parameters
    ----------
    section : dataclass instance
        A section of optional keys.

    Returns
    -------
    dict
        The fields that are not None.
    """
    return {f.name: getattr(section, f.name) for f in fields(section) if getattr(section, f.name) is not None}
