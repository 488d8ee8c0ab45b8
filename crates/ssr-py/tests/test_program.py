"""Programs: read from words, written as JSON, decided on."""

import json

import pytest

import ssr


def test_plan_reads_two_moves_and_a_pronoun(cascade):
    program = cascade.plan("put the blue block in the yellow bowl, then stack the red block on it")
    assert len(program) == 2
    first, second = program.steps
    assert first["move"] == {"kind": "block", "color": "blue", "form": {"unique": {}}}
    assert first["to"]["relation"] == "in"
    assert second["to"] == {
        "relation": "on",
        "of": [{"kind": "block", "color": "blue", "form": {"moved": 0}}],
    }
    assert program.descriptions[0] == "put the blue block in the yellow bowl"


def test_json_round_trips_and_names_the_bad_field():
    program = ssr.Program.read("put the second red block from the left in the front left corner of the table")
    text = program.to_json()
    assert json.loads(text)["version"] == 1
    assert ssr.Program.from_json(text) == program
    bad = json.loads(text)
    bad["steps"][0]["to"]["at"] = ["front", "back"]
    with pytest.raises(ssr.InvalidInput) as info:
        ssr.Program.from_json(json.dumps(bad))
    assert "steps[0].to.at" in str(info.value)


def test_a_refusal_of_the_reader_names_its_words():
    text = "put the red block 10 cm behind the blue bowl"
    with pytest.raises(ssr.Refused) as info:
        ssr.Program.read(text)
    assert info.value.kind == "measure"
    (word,) = info.value.words
    assert word["word"] == "10 cm"
    assert text[word["start"] : word["end"]] == "10 cm"
    assert word["position"] == 4


def test_decide_from_a_program_as_from_its_words(cascade, scene, observation):
    from_words = cascade.decide(scene.instruction, **observation)
    program = ssr.Program.from_json(from_words.program.to_json())
    from_program = cascade.decide(program=program, **observation)
    assert from_program.pick == from_words.pick
    assert from_program.place == from_words.place
    assert scene.execute(from_program).success


def test_a_program_of_two_steps_is_decided_one_step_at_a_time(cascade, observation):
    program = cascade.plan(
        "put the gray block in the right cyan bowl and the red block behind it"
    )
    decision = cascade.decide(program=program, **observation)
    assert decision.step == 0 and not decision.done
    # The second step is handed back, its "it" now the gray block by colour.
    assert decision.remaining.descriptions == ["put the red block behind the gray block"]


def test_instruction_and_program_together_are_refused(cascade, scene, observation):
    with pytest.raises(ssr.InvalidInput):
        cascade.decide(scene.instruction, program=cascade.plan(scene.instruction), **observation)
