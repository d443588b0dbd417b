"""swarmgcs's ground station. Importing it points numba's cache at a directory keyed by the
kernels' source (gcs._numba_cache: numba does not see edits in a kernel's callees)."""

from gcs._numba_cache import configure as _configure_numba_cache

_configure_numba_cache()
