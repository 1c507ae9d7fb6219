"""Word-level tokenizer for intents and gain texts of the ``small`` backbone, saved in the checkpoint JSON.

Text is lower-cased and split into words (letters/digits, with an optional apostrophe suffix) and
single punctuation marks. The vocabulary is built from training texts; words never seen map to
``<unk>``. Ids 0–3 are the specials ``<pad> <unk> <bos> <eos>``.
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Iterable

_WORD = re.compile(r"[a-z0-9]+(?:'[a-z]+)?|[^\sa-z0-9]")
_NO_SPACE_BEFORE = set(".,;:!?)]}'%")


class WordTokenizer:
    """Word-level vocabulary; ``encode`` → ids, ``decode`` → normalised text."""

    PAD, UNK, BOS, EOS = 0, 1, 2, 3
    SPECIALS = ("<pad>", "<unk>", "<bos>", "<eos>")

    def __init__(self, vocab: Iterable[str]) -> None:
        words = list(vocab)
        if tuple(words[:4]) != self.SPECIALS:
            words = list(self.SPECIALS) + [w for w in words if w not in self.SPECIALS]
        if len(set(words)) != len(words):
            raise ValueError("WordTokenizer: duplicate words in the vocabulary")
        self.itos = words
        self.stoi = {w: i for i, w in enumerate(words)}

    @staticmethod
    def split(text: str) -> list[str]:
        return _WORD.findall(text.lower())

    @classmethod
    def build(cls, texts: Iterable[str], min_count: int = 1, max_size: int | None = None) -> WordTokenizer:
        """Vocabulary of the words in ``texts`` seen at least ``min_count`` times (most frequent first)."""
        counts = Counter(w for t in texts for w in cls.split(t))
        words = sorted((w for w, c in counts.items() if c >= min_count), key=lambda w: (-counts[w], w))
        if max_size is not None:
            words = words[: max(0, max_size - len(cls.SPECIALS))]
        return cls(list(cls.SPECIALS) + words)

    def __len__(self) -> int:
        return len(self.itos)

    def encode(self, text: str) -> list[int]:
        return [self.stoi.get(w, self.UNK) for w in self.split(text)]

    def decode(self, ids: Iterable[int]) -> str:
        """Text of ``ids``, stopping at ``<eos>`` and skipping ``<pad>``/``<bos>``."""
        out: list[str] = []
        for i in ids:
            i = int(i)
            if i == self.EOS:
                break
            if i in (self.PAD, self.BOS):
                continue
            w = self.itos[i] if 0 <= i < len(self.itos) else "<unk>"
            if out and (w[0] in _NO_SPACE_BEFORE or w.startswith("'")):
                out[-1] += w
            else:
                out.append(w)
        return " ".join(out)

    def normalize(self, text: str) -> str:
        """The text as the model sees and writes it (lower case, unknown words as ``<unk>``)."""
        return self.decode(self.encode(text))

    def to_dict(self) -> dict:
        return {"type": "word", "vocab": self.itos}

    @classmethod
    def from_dict(cls, d: dict) -> WordTokenizer:
        if d.get("type") != "word" or not isinstance(d.get("vocab"), list):
            raise ValueError(f"not a word tokenizer description: keys {sorted(d)}")
        return cls(d["vocab"])
