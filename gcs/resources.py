"""Files shipped inside the packages (package data), found through ``importlib.resources``.

Nothing in swarmgcs locates a data file relative to the repository checkout: the scenarios,
the operator recordings, the JSBSim airframe, the console's stylesheet and the 3-D view's
bundle all live inside a package and are found the same way in an editable install, a wheel
installed into site-packages, or a source checkout on ``sys.path``:

    data_path("scenarios", "canyon.toml")
    data_path("gcs.web", "static")          # the bundle scripts/build-web.sh writes

A wheel installed by pip is unpacked on disk, so the resource is a real ``Path``; an archive
install (a zipapp) is not supported and says so.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

__all__ = ["data_path"]


def data_path(package: str, *parts: str) -> Path:
    """The file or folder ``parts`` inside ``package`` (it need not exist yet)."""
    resource = files(package).joinpath(*parts)
    if not isinstance(resource, Path):
        raise RuntimeError(f"{package}: installed as an archive ({resource!r}); swarmgcs needs an unpacked install")
    return resource
