"""Word-level tokenizer for intents and gain texts of the ``small`` backbone, saved in the checkpoint JSON.

Text is lower-cased and split into words (letters/digits, with an optional apostrophe suffix) and
single punctuation marks. The vocabulary is built from training texts. Ids 0–3 are the specials
``<pad> <unk> <bos> <eos>``.

Without subwords (the default, and every dict written before subwords existed) words never seen map
to ``<unk>``. With ``subwords`` the vocabulary also holds WordPiece-style pieces — word-initial
pieces (``"scan"``, ``"a"``) and continuation pieces (``"##ned"``, ``"##a"``) — and an unknown word
is split greedily, longest match first, into a first piece and ``##`` pieces; only a word no pieces
cover (a character outside them, e.g. ``"é"``) becomes ``<unk>``. Known words keep their single id.
"""

from __future__ import annotations

import re
import string
from collections import Counter
from collections.abc import Iterable

_WORD = re.compile(r"[a-z0-9]+(?:'[a-z]+)?|[^\sa-z0-9]")
_NO_SPACE_BEFORE = set(".,;:!?)]}'%")
CONT = "##"  # prefix of continuation pieces
_CHARS = string.ascii_lowercase + string.digits
_PIECE_LENGTHS = range(2, 7)  # lengths of the learned prefixes and suffixes
_CACHE_SIZE = 4096


class WordTokenizer:
    """Word-level vocabulary (optionally with subword pieces); ``encode`` → ids, ``decode`` → normalised text."""

    PAD, UNK, BOS, EOS = 0, 1, 2, 3
    SPECIALS = ("<pad>", "<unk>", "<bos>", "<eos>")

    def __init__(self, vocab: Iterable[str], subwords: bool = False) -> None:
        words = list(vocab)
        if tuple(words[:4]) != self.SPECIALS:
            words = list(self.SPECIALS) + [w for w in words if w not in self.SPECIALS]
        if len(set(words)) != len(words):
            raise ValueError("WordTokenizer: duplicate words in the vocabulary")
        self.itos = words
        self.stoi = {w: i for i, w in enumerate(words)}
        self.subwords = bool(subwords)
        # longest first / continuation piece, to bound the greedy search
        body = [w for w in words[4:] if not w.startswith(CONT)]
        cont = [w[len(CONT) :] for w in words[4:] if w.startswith(CONT) and len(w) > len(CONT)]
        self._max_first = max(map(len, body), default=0)
        self._max_cont = max(map(len, cont), default=0)
        self._cache: dict[str, list[int]] = {}

    @staticmethod
    def split(text: str) -> list[str]:
        return _WORD.findall(text.lower())

    @classmethod
    def build(
        cls,
        texts: Iterable[str],
        min_count: int = 1,
        max_size: int | None = None,
        subwords: bool = False,
        max_pieces: int = 300,
    ) -> WordTokenizer:
        """Vocabulary of the words in ``texts`` seen at least ``min_count`` times (most frequent first).

        ``max_size`` caps the whole-word part (specials included), as without subwords. With
        ``subwords`` the pieces follow the words (so known words get the same ids either way): every
        letter and digit as a word-initial piece and as ``##`` piece, then up to ``max_pieces``
        learned prefixes and ``##`` suffixes of 2–6 characters, taken from all training words (rare
        ones included) and ranked by how many distinct words share them, then by occurrences.
        """
        counts = Counter(w for t in texts for w in cls.split(t))
        words = sorted((w for w, c in counts.items() if c >= min_count), key=lambda w: (-counts[w], w))
        if max_size is not None:
            words = words[: max(0, max_size - len(cls.SPECIALS))]
        vocab = list(cls.SPECIALS) + words
        if subwords:
            vocab += cls._learn_pieces(counts, set(vocab), max_pieces)
        return cls(vocab, subwords=subwords)

    @staticmethod
    def _learn_pieces(counts: Counter, taken: set[str], max_pieces: int) -> list[str]:
        """Single characters (both kinds), then the most shared prefixes / ``##`` suffixes not in ``taken``."""
        pieces = [p for p in [*_CHARS, *(CONT + c for c in _CHARS)] if p not in taken]
        types: Counter = Counter()  # distinct words with the piece
        tokens: Counter = Counter()  # occurrences of those words
        for w, c in counts.items():
            if not w[0].isalnum():  # punctuation marks are single tokens
                continue
            for n in _PIECE_LENGTHS:
                if n >= len(w):
                    break
                for p in (w[:n], CONT + w[-n:]):
                    types[p] += 1
                    tokens[p] += c
        have = taken | set(pieces)
        ranked = sorted((p for p in types if p not in have), key=lambda p: (-types[p], -tokens[p], p))
        return pieces + ranked[: max(0, max_pieces)]

    def __len__(self) -> int:
        return len(self.itos)

    def encode(self, text: str) -> list[int]:
        if not self.subwords:
            return [self.stoi.get(w, self.UNK) for w in self.split(text)]
        out: list[int] = []
        for w in self.split(text):
            i = self.stoi.get(w)
            if i is not None:
                out.append(i)
            else:
                out.extend(self._pieces(w))
        return out

    def _pieces(self, word: str) -> list[int]:
        """Greedy longest-match-first WordPiece ids of an unknown ``word``; ``[UNK]`` if not covered."""
        hit = self._cache.get(word)
        if hit is not None:
            return hit
        ids: list[int] = []
        start = 0
        while start < len(word):
            prefix = CONT if start else ""
            limit = self._max_cont if start else self._max_first
            for end in range(min(len(word), start + limit), start, -1):
                i = self.stoi.get(prefix + word[start:end])
                if i is not None:
                    ids.append(i)
                    start = end
                    break
            else:
                ids = [self.UNK]
                break
        if len(self._cache) >= _CACHE_SIZE:
            self._cache.clear()
        self._cache[word] = ids
        return ids

    def decode(self, ids: Iterable[int]) -> str:
        """Text of ``ids``, stopping at ``<eos>`` and skipping ``<pad>``/``<bos>``; ``##`` pieces join the previous token."""
        out: list[str] = []
        for i in ids:
            i = int(i)
            if i == self.EOS:
                break
            if i in (self.PAD, self.BOS):
                continue
            w = self.itos[i] if 0 <= i < len(self.itos) else "<unk>"
            if self.subwords and w.startswith(CONT) and len(w) > len(CONT):
                if out:
                    out[-1] += w[len(CONT) :]
                else:
                    out.append(w[len(CONT) :])
            elif out and (w[0] in _NO_SPACE_BEFORE or w.startswith("'")):
                out[-1] += w
            else:
                out.append(w)
        return " ".join(out)

    def normalize(self, text: str) -> str:
        """The text as the model sees and writes it (lower case, uncovered words as ``<unk>``)."""
        return self.decode(self.encode(text))

    def to_dict(self) -> dict:
        """``{"type": "word", "vocab": [...]}``, plus ``"subwords": true`` when pieces are used."""
        d: dict = {"type": "word", "vocab": self.itos}
        if self.subwords:
            d["subwords"] = True
        return d

    @classmethod
    def from_dict(cls, d: dict) -> WordTokenizer:
        if d.get("type") != "word" or not isinstance(d.get("vocab"), list):
            raise ValueError(f"not a word tokenizer description: keys {sorted(d)}")
        subwords = d.get("subwords", False)
        if not isinstance(subwords, bool):
            raise ValueError(
                f"word tokenizer description: 'subwords' must be true or false, got {subwords!r}"
            )
        return cls(d["vocab"], subwords=subwords)
