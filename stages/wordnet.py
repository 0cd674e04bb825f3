"""Install WordNet 3.0 from Debian's packages into an nltk_data directory the project owns.

Debian's ``wordnet-base`` ships the database files under /usr/share/wordnet and
``wordnet-sense-index`` adds ``index.sense``; nltk's reader also needs ``lexnames`` (the table of
lexicographer files, fixed for WordNet 3.0), which Debian does not ship, so we write it.
Usage: ``python -m stages.wordnet DEST`` (the Makefile's setup does this).
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

DEBIAN_DIRS = (Path("/usr/share/wordnet"), Path("/usr/share/wordnet/dict"))

# WordNet 3.0's lexicographer files: number, name, syntactic category (1 noun, 2 verb, 3 adj, 4 adv).
LEXNAMES = [
    ("adj.all", 3), ("adj.pert", 3), ("adv.all", 4), ("noun.Tops", 1), ("noun.act", 1),
    ("noun.animal", 1), ("noun.artifact", 1), ("noun.attribute", 1), ("noun.body", 1),
    ("noun.cognition", 1), ("noun.communication", 1), ("noun.event", 1), ("noun.feeling", 1),
    ("noun.food", 1), ("noun.group", 1), ("noun.location", 1), ("noun.motive", 1),
    ("noun.object", 1), ("noun.person", 1), ("noun.phenomenon", 1), ("noun.plant", 1),
    ("noun.possession", 1), ("noun.process", 1), ("noun.quantity", 1), ("noun.relation", 1),
    ("noun.shape", 1), ("noun.state", 1), ("noun.substance", 1), ("noun.time", 1),
    ("verb.body", 2), ("verb.change", 2), ("verb.cognition", 2), ("verb.communication", 2),
    ("verb.competition", 2), ("verb.consumption", 2), ("verb.contact", 2), ("verb.creation", 2),
    ("verb.emotion", 2), ("verb.motion", 2), ("verb.perception", 2), ("verb.possession", 2),
    ("verb.social", 2), ("verb.stative", 2), ("verb.weather", 2), ("adj.ppl", 3),
]

NEEDED = [f"{kind}.{pos}" for kind in ("data", "index") for pos in ("noun", "verb", "adj", "adv")]
EXC = [f"{pos}.exc" for pos in ("noun", "verb", "adj", "adv")]


def project_nltk_dir() -> Path:
    """The nltk_data directory `make setup` fills: ``.nltk_data`` at the checkout's root."""
    return Path(__file__).resolve().parents[1] / ".nltk_data"


def use_project_nltk_data() -> None:
    """Point nltk at the project's WordNet unless NLTK_DATA is already set (call before importing nltk)."""
    d = project_nltk_dir()
    if "NLTK_DATA" not in os.environ and (d / "corpora" / "wordnet").is_dir():
        os.environ["NLTK_DATA"] = str(d)


def lexnames_text() -> str:
    return "".join(f"{i:02d}\t{name}\t{cat}\n" for i, (name, cat) in enumerate(LEXNAMES))


def find_source() -> Path | None:
    for d in DEBIAN_DIRS:
        if all((d / f).is_file() for f in NEEDED):
            return d
    return None


def install(dest: str | os.PathLike) -> Path:
    """Copy the Debian WordNet files to ``dest/corpora/wordnet`` and write ``lexnames``."""
    src = find_source()
    if src is None:
        raise SystemExit(
            "WordNet 3.0 not found under /usr/share/wordnet: install Debian's wordnet-base and "
            "wordnet-sense-index (apt-get install wordnet-base wordnet-sense-index)"
        )
    out = Path(dest) / "corpora" / "wordnet"
    out.mkdir(parents=True, exist_ok=True)
    for f in NEEDED + EXC + ["index.sense"]:
        if (src / f).is_file():
            shutil.copyfile(src / f, out / f)
    (out / "lexnames").write_text(lexnames_text())
    return out


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit("usage: python -m stages.wordnet NLTK_DATA_DIR")
    print(f"WordNet 3.0 installed in {install(sys.argv[1])}")
