"""Words, class-name splits and the lexicon's phrase search."""

from __future__ import annotations

from stages.tag.lexicon import build_lexicon, fold, split_camel, to_ascii, word_matches, words


def test_words_split_punctuation_and_fold_accents():
    assert words("Turn left, then face the sink.") == ["Turn", "left", ",", "then", "face", "the", "sink", "."]
    assert words("the café's table") == ["the", "cafe's", "table"]
    assert words("   ") == [] and words("日本語") == []
    assert to_ascii("naïve") == "naive"
    # Joining sentences with a space concatenates their word lists (spans of merged steps rely on it).
    a, b = "Pick up the knife.", "Go to the sink"
    assert words(a + " " + b) == words(a) + words(b)


def test_split_camel_and_fold():
    assert split_camel("CounterTop") == ["counter", "top"]
    assert split_camel("TVStand") == ["tv", "stand"]
    assert split_camel("CD") == ["cd"]
    assert fold("Knives") == "knife" and fold("potatoes") == "potato" and fold("glass") == "glass"
    assert fold("Cabinets") == "cabinet"


def test_typos_only_in_long_words():
    assert word_matches("refridgerator", "refrigerator")
    assert word_matches("mircowave", "microwave")  # adjacent swap
    assert not word_matches("lamb", "lamp")  # short words must match exactly
    assert not word_matches("microwaves", "fridge")


def test_find_prefers_the_class_name_and_grows_to_longest_phrase():
    lex = build_lexicon(use_wordnet=False)
    toks = words("put the bar of soap on the counter top")
    # "bar" is a CounterTop synonym but the class's own name comes first in priority.
    assert lex.find(toks, "CounterTop") == (7, 9)
    assert lex.find(words("pick up the butter knife"), "ButterKnife") == (3, 5)
    assert lex.find(words("pick up the knife"), "butterknife") == (3, 4)
    assert lex.find(words("walk to the refrigerator"), "Fridge") == (3, 4)
    assert lex.find(words("walk to the fridge"), "Microwave") is None


def test_find_respects_taken_words_and_slices():
    lex = build_lexicon(use_wordnet=False)
    toks = words("put the lamp next to the other lamp")
    assert lex.find(toks, "DeskLamp") == (2, 3)
    assert lex.find(toks, "FloorLamp", taken={2}) == (7, 8)
    assert lex.find(words("take the slice of apple"), "AppleSliced") == (2, 5)
    assert lex.find(words("take the apple slice"), "AppleSliced") == (2, 4)


def test_wordnet_lemmas_extend_the_lexicon():
    with_wn = build_lexicon(use_wordnet=True)
    without = build_lexicon(use_wordnet=False)
    assert ("electric", "refrigerator") in with_wn.lookup("Fridge")
    assert ("electric", "refrigerator") not in without.lookup("Fridge")


def test_spans_grow_over_the_whole_name_and_slices_of_other_food():
    lex = build_lexicon(use_wordnet=False)
    toks = words("Pick up the orange tennis racquet from the ground.")
    assert lex.find(toks, "TennisRacket") == (4, 6)  # grown leftwards over "tennis"
    assert lex.find(words("Pick up a slice of potato."), "TomatoSliced") == (3, 6)
    assert fold("tennis") == "tennis"


def test_no_typo_matches_for_english_words():
    lex = build_lexicon(use_wordnet=True)
    # "close" is a word, not a typo of WordNet's "closet" (a Cabinet lemma).
    assert lex.find(words("open the door and close the door"), "Cabinet") is None
    assert lex.find(words("pick up the laddle"), "Ladle") == (3, 4)  # not a word: a typo
    assert not word_matches("form", "fork")


def test_wordnet_lemmas_skip_other_senses_and_other_classes_names():
    lex = build_lexicon(use_wordnet=True)
    assert ("soap",) not in lex.lookup("Ladle")  # via "scoop"'s drug sense; and SoapBar's word
    assert ("can",) not in lex.lookup("Toilet") and ("bathroom",) not in lex.lookup("Toilet")
    assert ("spud",) in lex.lookup("Potato")


def test_names_inside_another_class_phrase_are_passed_over_or_taken_whole():
    lex = build_lexicon(use_wordnet=True)
    # "toilet" inside "toilet paper" names the paper, not the toilet: the free-standing one is taken.
    assert lex.find(words("put the toilet paper on the back of the toilet"), "Toilet") == (9, 10)
    # No free-standing name: the annotator's whole phrase, as it is tagged for its own class.
    assert lex.find(words("pick up the salt shaker"), "PepperShaker") == (3, 5)
    assert lex.find(words("Pick up the frying pan from the oven."), "Pot") == (3, 5)
    assert lex.find(words("pick up the butter knife"), "Knife") == (3, 5)
    # "Slice tomato ..." is the verb and its object, not the piece "slice tomato".
    assert lex.find(words("Slice tomato on the table"), "Tomato") == (1, 2)
    assert lex.find(words("Pick up the slice tomato"), "TomatoSliced") == (3, 5)


def test_slice_phrases_take_an_article():
    lex = build_lexicon(use_wordnet=False)
    assert lex.find(words("grab a slice of the apple"), "AppleSliced") == (2, 6)
    assert lex.find(words("grab a piece of the apple"), "PotatoSliced") == (2, 6)  # another food's slice, whole
