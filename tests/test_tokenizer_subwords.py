"""Subword (WordPiece-style) fallback of the small backbone's WordTokenizer."""

import json
from pathlib import Path

import pytest

from lime_sim.policy.tokenizer import WordTokenizer

TEXTS = [
    "Look under the table.",
    "go to the sofa",
    "scan the mug on the shelf",
    "the scanned shelf is left of the sofa",
    "looking at the mugs, then turning left",
    "turned right and looked at the tables",
]
#: the checkpoints the package ships (every one is trained with the subword fallback)
# the shipped LIME checkpoints (their config has an architecture; the category verifier's has none)
SHIPPED = sorted(p.parent for p in (Path(__file__).parents[1] / "lime_sim" / "checkpoints").glob("*/config.json")
                 if "architecture" in json.loads(p.read_text()))


@pytest.fixture(scope="module")
def old_format_checkpoint(tmp_path_factory):
    """A tiny checkpoint with the tokenizer format saved before the subword fallback (built here, seeded)."""
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    from tiny_checkpoints import make_tiny_checkpoint

    return make_tiny_checkpoint(tmp_path_factory.mktemp("old") / "ck", steps=1, subwords=False)


def test_hand_computed_split():
    tok = WordTokenizer(
        ["<pad>", "<unk>", "<bos>", "<eos>", "the", "mug", "scan", "sc", "##ned", "##n", "##e", "##d"],
        subwords=True,
    )
    # greedy longest match first: "scan" beats "sc", then "##ned" beats "##n"
    assert tok.encode("the scanned mug") == [
        tok.stoi["the"],
        tok.stoi["scan"],
        tok.stoi["##ned"],
        tok.stoi["mug"],
    ]
    assert tok.encode("scanne") == [tok.stoi["scan"], tok.stoi["##n"], tok.stoi["##e"]]
    assert tok.decode(tok.encode("The scanned mug")) == "the scanned mug"
    # a word whose remainder no piece covers is one <unk>, not a partial split
    assert tok.encode("scanx mug") == [WordTokenizer.UNK, tok.stoi["mug"]]
    assert tok.encode("xscan") == [WordTokenizer.UNK]


def test_build_pieces():
    plain = WordTokenizer.build(TEXTS)
    tok = WordTokenizer.build(TEXTS, subwords=True)
    for c in "abcdefghijklmnopqrstuvwxyz0123456789":
        assert c in tok.stoi and "##" + c in tok.stoi
    assert {"##ed", "##ing", "##s", "look"} <= set(tok.stoi)
    pieces = tok.itos[len(plain) :]
    assert all(1 <= len(p.removeprefix("##")) <= 6 for p in pieces)
    assert len(tok.itos) == len(set(tok.itos))
    chars = [c for c in "abcdefghijklmnopqrstuvwxyz0123456789" if c not in plain.stoi]
    few = WordTokenizer.build(TEXTS, subwords=True, max_pieces=5)
    assert len(few) == len(plain) + len(chars) + 36 + 5
    assert not plain.subwords  # default off


def test_known_words_identical_with_and_without_subwords():
    plain, sub = WordTokenizer.build(TEXTS), WordTokenizer.build(TEXTS, subwords=True)
    assert sub.itos[: len(plain)] == plain.itos
    for t in TEXTS:
        assert sub.encode(t) == plain.encode(t)
        assert sub.normalize(t) == plain.normalize(t)
    capped_plain, capped_sub = (
        WordTokenizer.build(TEXTS, max_size=10),
        WordTokenizer.build(TEXTS, max_size=10, subwords=True),
    )
    assert capped_sub.itos[:10] == capped_plain.itos
    assert capped_sub.encode(" ".join(capped_plain.itos[4:])) == capped_plain.encode(
        " ".join(capped_plain.itos[4:])
    )


def test_decode_round_trip_unknown_words():
    tok = WordTokenizer.build(TEXTS, subwords=True)
    text = "the rescanned bookshelves, then zigzag 42 times."
    ids = tok.encode(text)
    assert WordTokenizer.UNK not in ids
    assert len(ids) > len(WordTokenizer.split(text))  # unknown words were split
    assert tok.decode(ids) == text
    assert tok.decode([*tok.encode("scanning"), WordTokenizer.EOS, *tok.encode("mug")]) == "scanning"
    # without subwords the same text loses its unknown words
    assert "<unk>" in WordTokenizer.build(TEXTS).normalize(text)


def test_character_outside_pieces_is_unk():
    tok = WordTokenizer.build(TEXTS, subwords=True)
    assert tok.encode("é") == [WordTokenizer.UNK]
    assert tok.encode("x'q") == [WordTokenizer.UNK]  # no piece holds the apostrophe
    assert tok.normalize("the café @ left") == "the caf <unk> <unk> left"


def test_dict_round_trip():
    tok = WordTokenizer.build(TEXTS, subwords=True)
    d = json.loads(json.dumps(tok.to_dict()))
    assert d["type"] == "word" and d["subwords"] is True and d["vocab"] == tok.itos
    back = WordTokenizer.from_dict(d)
    assert back.subwords and back.itos == tok.itos
    assert back.encode("the rescanned mugs") == tok.encode("the rescanned mugs")
    with pytest.raises(ValueError):
        WordTokenizer.from_dict({**d, "subwords": "yes"})


def test_old_dict_behaves_as_before():
    plain = WordTokenizer.build(TEXTS)
    d = plain.to_dict()
    assert d == {"type": "word", "vocab": plain.itos}  # unchanged format without subwords
    # an old dict whose vocab happens to hold "##" strings still treats them as plain words
    old = WordTokenizer.from_dict(
        {"type": "word", "vocab": [*WordTokenizer.SPECIALS, "the", "scan", "##ned"]}
    )
    assert not old.subwords
    assert old.encode("the scanned") == [old.stoi["the"], WordTokenizer.UNK]
    assert old.decode([old.stoi["the"], WordTokenizer.UNK]) == "the <unk>"
    assert old.to_dict() == {"type": "word", "vocab": old.itos}


def test_old_format_checkpoint_tokenizer_unchanged(old_format_checkpoint):
    ckpt = old_format_checkpoint
    stored = json.loads((ckpt / "config.json").read_text())["architecture"]["backbone"]["tokenizer"]
    assert "subwords" not in stored
    vocab = stored["vocab"]
    tok = WordTokenizer.from_dict(stored)
    assert not tok.subwords and tok.itos == vocab and tok.to_dict() == stored
    text = "look at the scanned mug, then go left of the sofa!"
    # the old behaviour: a plain vocabulary lookup with <unk> for the rest
    assert tok.encode(text) == [
        vocab.index(w) if w in vocab else WordTokenizer.UNK for w in WordTokenizer.split(text)
    ]


def test_old_format_checkpoint_loads(old_format_checkpoint):
    ckpt = old_format_checkpoint
    pytest.importorskip("torch")
    pytest.importorskip("safetensors")
    from lime_sim.policy.checkpoint import load_checkpoint

    model = load_checkpoint(ckpt)
    stored = json.loads((ckpt / "config.json").read_text())["architecture"]["backbone"]["tokenizer"]
    tok = model.backbone.tokenizer
    assert not tok.subwords and tok.itos == stored["vocab"]
    assert model.architecture()["backbone"]["tokenizer"] == stored


def test_the_package_ships_checkpoints():
    assert SHIPPED, "no checkpoint under lime_sim/checkpoints"


@pytest.mark.parametrize("ckpt", SHIPPED, ids=lambda p: p.name)
def test_subword_checkpoint_has_no_unk_for_benchmark_words(ckpt):
    stored = json.loads((ckpt / "config.json").read_text())["architecture"]["backbone"]["tokenizer"]
    tok = WordTokenizer.from_dict(stored)
    assert tok.subwords and tok.to_dict() == stored
    # "scanned" (the benchmark's "scanned mug") was never a training word: pieces, not <unk>
    ids = tok.encode("go to the scanned mug")
    assert WordTokenizer.UNK not in ids
    assert tok.decode(ids) == "go to the scanned mug"
