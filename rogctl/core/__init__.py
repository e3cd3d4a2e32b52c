"""The algorithms (DESIGN §2), importable without the CLI.

Importing the package first points numba's cache at the directory of this version of the compiled
modules (:mod:`rogctl.core.compile_cache`), before any of them is imported."""

from rogctl.core.compile_cache import use_versioned_cache

use_versioned_cache()
