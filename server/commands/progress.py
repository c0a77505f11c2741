"""One progress bar for every command (tqdm), driven by progress(fraction) callbacks."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

from tqdm import tqdm


@contextlib.contextmanager
def progress_bar(desc: str, enabled: bool = True) -> Iterator[Callable[[float], None]]:
    """A tqdm bar on stderr; the yielded callable takes the fraction done in [0, 1]."""
    bar = tqdm(
        total=1000,
        desc=desc,
        unit="‰",
        disable=not enabled,
        leave=False,
        bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}",
    )

    def progress(fraction: float) -> None:
        bar.update(max(0, int(round(fraction * 1000)) - bar.n))

    try:
        yield progress
    finally:
        bar.close()
