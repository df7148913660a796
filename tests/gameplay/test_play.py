"""BatchRunner: the same records as play_episode, and patient roles gathered into one batch."""

from __future__ import annotations

from gameplay.env import raw_env
from gameplay.play import BatchRunner, play_episode
from gameplay.policy import make_lineup
from scenarios.sets import load_game_set

GAMES = load_game_set("procedural:3:11")


class _Counting:
    """Wraps a policy; records the batch size of every call."""

    def __init__(self, inner, gathers_batch: bool):
        self.inner, self.gathers_batch, self.sizes = inner, gathers_batch, []

    def reset(self, seeds, slots=None):
        self.inner.reset(seeds, slots)

    def act(self, observations, infos=None, slots=None):
        self.sizes.append(len(observations))
        return self.inner.act(observations, infos, slots)


def _run(gathers: bool):
    lineup = make_lineup("follower", "template", "template", "every:2")
    guide = _Counting(lineup["guide"], gathers)
    lineup["guide"] = guide
    episodes = [(k % len(GAMES), 100 + k) for k in range(12)]
    runner = BatchRunner(lambda: raw_env(games=GAMES, mode="general", max_steps=20), lineup, batch_size=6)
    return runner.run(episodes), guide.sizes, episodes


def test_a_patient_guide_is_asked_in_bigger_batches_with_the_same_records():
    plain, plain_sizes, episodes = _run(False)
    gathered, sizes, _ = _run(True)
    assert [r.to_json() for r in gathered] == [r.to_json() for r in plain]
    assert sum(sizes) == sum(plain_sizes)  # the same answers...
    assert len(sizes) < len(plain_sizes)  # ...in fewer, larger calls
    lineup = make_lineup("follower", "template", "template", "every:2")
    env = raw_env(games=GAMES, mode="general", max_steps=20)
    g, seed = episodes[4]
    assert play_episode(env, lineup, seed, g).to_json() == gathered[4].to_json()
