"""Preloaded by the build pool's forkserver only: the forkserver dies with the build process
(see :mod:`reach_icr.database.hygiene`). Importing it anywhere else would tie that process to
its parent, so nothing else imports it."""

from .hygiene import die_with_parent

die_with_parent()
