"""The replay registry: finished drives' replays from every front end, for the viewer to play.

A drive job of the API, a click on the viewer's Drive button or an example script adds its
replay here; listeners (each viewer) are told of every new one. Entries keep the Track the run
drove, so an uploaded circuit is drawn without looking it up again.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from .registry import NamedRegistry


@dataclasses.dataclass(frozen=True)
class ReplayEntry:
    """A named replay (the ``replay`` dict of a DriveResult), its Track (or None) and the job it came from."""

    name: str
    replay: Mapping[str, Any]
    track: Any = None
    job_id: str | None = None


class ReplayRegistry(NamedRegistry[ReplayEntry]):
    """Named replays in arrival order (at most ``max_entries``, oldest dropped), with listeners."""

    def add(self, name: str, replay: Mapping[str, Any], track: Any = None, job_id: str | None = None) -> ReplayEntry:
        """Keep ``replay`` under ``name`` (a taken name gets ' (2)', ' (3)' ...) and tell the listeners."""
        return self._keep(name, lambda unique: ReplayEntry(unique, replay, track, job_id))

    def for_job(self, job_id: str) -> list[ReplayEntry]:
        """The replays a job added, in the order it added them."""
        return [e for e in self.entries() if e.job_id == job_id]
