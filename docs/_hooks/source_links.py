"""mkdocs hook: links from a page to the repository's source files become the file's path in code.

The site holds only ``docs/``; a link such as ``[registry](../python/pavedem/scenarios/registry.py)`` has no
target in it. Such links (to ``python/``, ``crates/``, ``bench/``, ``tests/``, ``scenarios/`` or a top-level file)
are rendered as the link text followed by the repository path, so pages may point at the code and the strict
build still fails on every other broken link.
"""

from __future__ import annotations

import re

_SOURCE = re.compile(
    r"\[([^\]]+)\]\((?:\.\./)+((?:python|crates|bench|tests|scenarios)/[^)\s]+|[A-Za-z_-]+\.(?:md|toml|yml))\)"
)


def on_page_markdown(markdown: str, **_kwargs) -> str:
    """Replace ``[text](../path)`` links to repository files by ``text (`path`)``."""

    def repl(m: re.Match) -> str:
        text, path = m.group(1), m.group(2)
        return text if text.strip("`") == path else f"{text} (`{path}`)"

    return _SOURCE.sub(repl, markdown)
