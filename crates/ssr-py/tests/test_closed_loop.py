"""A task of several moves in the closed loop: decide, execute, look again."""

import pytest

import ssr


def play(cascade, task):
    program = cascade.plan(task.instruction)
    decisions = []
    while task.moves < task.move_limit:
        decision = cascade.decide(program=program, **task.render_cameras())
        decisions.append(decision)
        if decision.done:
            break
        task.execute(decision)
        program = decision.remaining
    return decisions


def test_a_stack_is_built_move_by_move_and_then_done(cascade):
    task = ssr.TaskScene.test("stack", "seen", 0)
    decisions = play(cascade, task)
    assert task.succeeded(), task.goals_met()
    moves = [d for d in decisions if not d.done]
    assert len(moves) == task.oracle_moves
    # Each move serves the first step of what the move before left to do,
    # and leaves one step fewer.
    for before, after in zip(moves, moves[1:]):
        assert len(after.program) == len(before.program) - 1
        assert after.step == 0
    assert len(moves[-1].remaining) == 0
    # The last block goes onto the stack: its place stands a block above
    # the one below it.
    assert moves[-1].place.position[2] > 0.07


def test_a_done_decision_has_no_move(cascade):
    task = ssr.TaskScene.test("blocks-in-bowls", "seen", 1)
    play(cascade, task)
    assert task.succeeded()
    done = cascade.decide(program=cascade.plan(task.instruction), **task.render_cameras())
    assert done.done and done.step is None and len(done.remaining) == 0
    with pytest.raises(ssr.SsrError, match="done"):
        done.pick
    with pytest.raises(ssr.InvalidInput):
        task.execute(done)
    assert repr(done) == "Decision(done=True)"


def test_an_unknown_task_is_named():
    with pytest.raises(ssr.InvalidInput, match="tower"):
        ssr.TaskScene.test("tower", "seen", 0)
