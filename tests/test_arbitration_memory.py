"""jde_runtime.core.arbitration_memory: a parent's answers, per situation, until it is commanded
again."""

from __future__ import annotations

from jde_runtime.core.arbitration_memory import Answer, ArbitrationMemory


def test_an_answer_is_recalled_for_the_same_situation_only():
    memory = ArbitrationMemory()
    assert memory.recall("nav", ["vff", "fg"], ["vff", "fg"]) is None
    memory.remember("nav", ["vff", "fg"], ["vff", "fg"], "vff")
    assert memory.recall("nav", ["vff", "fg"], ["vff", "fg"]) == Answer("vff")
    # Another READY set, another awake set or another parent is another situation.
    assert memory.recall("nav", ["fg"], ["vff", "fg"]) is None
    assert memory.recall("nav", ["vff", "fg"], ["vff", "fg", "give-way"]) is None
    assert memory.recall("other", ["vff", "fg"], ["vff", "fg"]) is None


def test_choosing_nobody_is_an_answer_too():
    memory = ArbitrationMemory()
    memory.remember("nav", [], ["vff", "fg"], None)
    assert memory.recall("nav", [], ["vff", "fg"]) == Answer(None)  # not "never asked"


def test_forgetting_a_parent_keeps_the_others():
    memory = ArbitrationMemory()
    memory.remember("nav", ["a", "b"], ["a", "b"], "a")
    memory.remember("other", ["c", "d"], ["c", "d"], "d")
    memory.forget("nav")
    assert memory.recall("nav", ["a", "b"], ["a", "b"]) is None
    assert memory.recall("other", ["c", "d"], ["c", "d"]) == Answer("d")
    memory.remember("nav", ["a", "b"], ["a", "b"], "b")  # asked again: the new answer
    assert memory.recall("nav", ["a", "b"], ["a", "b"]) == Answer("b")
