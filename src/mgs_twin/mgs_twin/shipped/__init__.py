"""What the project ships beside its code: scenarios, baselines, rig configs, study designs.

The files live in the repository under ``ros2_ws/{scenarios,baselines,rigs,studies}``
(where README and the docs name them); this package holds one symbolic link
to each folder, and ``setup.py`` declares their files as package data of
``mgs_twin.shipped``.  So they are found one way, with
:mod:`importlib.resources`, in every install:

* a checkout / editable install (``scripts/setup.sh``): the links resolve to
  the checkout's folders, so an edited scenario or a regenerated baseline is
  seen at once, with nothing to re-install;
* a wheel (``pip install src/mgs_twin``, non-editable): building the wheel
  copies the files behind the links into ``site-packages/mgs_twin/shipped/``.

Why package data and not the ament ``share/`` index: it needs no
``AMENT_PREFIX_PATH`` at run time (``ament_index_python`` does), it is found
the same way from an editable and a wheel install (an editable install copies
``data_files`` into ``<prefix>/share``, which then goes stale against the
checkout), and the lookup is the standard library's.

Also here: :func:`checkout_root` (the repository when the code runs from one,
for ``git describe`` and the ``bags/`` default) and :func:`default_bags_root`.
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Optional

__all__ = ["KINDS", "shipped_path", "checkout_root", "default_bags_root", "is_installed_copy"]

#: The shipped folders (each a link to ``ros2_ws/<kind>`` in the repository).
KINDS = ("scenarios", "baselines", "rigs", "studies")


def shipped_path(kind: str) -> Path:
    """The folder of shipped ``kind`` files (one of :data:`KINDS`).

    Returns
    -------
    pathlib.Path
        A real folder: ``ros2_ws/<kind>`` of the checkout (links resolved) or
        ``mgs_twin/shipped/<kind>`` of an installed wheel.

    Raises
    ------
    ValueError
        ``kind`` is not one of :data:`KINDS`.
    """
    if kind not in KINDS:
        raise ValueError(f"no shipped folder {kind!r}; choices: {', '.join(KINDS)}")
    # a regular package on the file system (zip_safe=False): files() is a real path
    return Path(str(resources.files(__name__) / kind)).resolve()


def checkout_root() -> Optional[Path]:
    """The repository this code runs from (editable install), else None.

    A checkout is recognised by its own layout around this file
    (``<root>/src/mgs_twin/mgs_twin/shipped``, ``<root>/ros2_ws``), never by a
    ``.git`` found further up (a venv inside some other repository).
    """
    here = Path(__file__).resolve().parent
    root = here.parents[3]
    if (here.parent.parent / "setup.py").is_file() and here.parents[1].name == "mgs_twin" \
            and (root / "ros2_ws").is_dir():
        return root
    return None


def is_installed_copy() -> bool:
    """True when running from an installed wheel (not a checkout)."""
    return checkout_root() is None


def default_bags_root() -> Path:
    """Where runs put their bags when no folder is given: ``bags/`` of the
    checkout, or ``./bags`` of the working directory for an installed package
    (as ``ros2 bag record`` writes into the working directory)."""
    root = checkout_root()
    return (root if root is not None else Path.cwd()) / "bags"
