"""Stable integer seeds derived from ids, the same in every process and on every node.

Python's `hash()` of a string is salted per process, so it cannot seed anything that must be
reproduced elsewhere (a Ray task, an env runner); a cryptographic digest can.
"""

from __future__ import annotations

import hashlib


def derive_seed(*parts: int | str) -> int:
    """A 63-bit seed that depends only on `parts` (ints and strings, in order)."""
    if not parts:
        raise ValueError("derive_seed needs at least one part")
    digest = hashlib.blake2b(digest_size=8)
    for part in parts:
        if isinstance(part, bool) or not isinstance(part, int | str):
            raise TypeError(f"seed parts must be int or str, got {part!r}")
        # Tag each part with its type and length so ("1", 2) and (12,) never collide.
        text = f"{type(part).__name__}:{len(str(part))}:{part};"
        digest.update(text.encode())
    return int.from_bytes(digest.digest(), "big") >> 1
