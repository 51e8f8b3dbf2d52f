"""The product's one exception root, which every package's own root is beneath.

It lives in body/, the bottom layer, because every package may import it there: evolution/
and sim/ sit below core/ and raise beneath it too.
"""

from __future__ import annotations

__all__ = ["GaitlabError"]


class GaitlabError(Exception):
    """Base of every error gaitlab raises on purpose (`except GaitlabError` catches them
    all, and nothing the product did not mean)."""
