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


def test_on_start_sees_each_episode_after_its_reset_before_any_policy():
    lineup = make_lineup("follower", "template", "template", "never")
    seen = []

    def fixed_dialog(env, episode):
        assert env.game.steps == 0 and env.game.game is GAMES.games[episode[0]]
        env.game.dialog_text = f"guide: go to game {episode[0]}"
        seen.append(episode)

    class _Reads:  # the follower, checking that every observation already holds the fixed dialog
        def reset(self, seeds, slots=None):
            lineup["navigator"].reset(seeds, slots)

        def act(self, observations, infos=None, slots=None):
            assert all(o["dialog"].startswith("guide: go to game") for o in observations)
            return lineup["navigator"].act(observations, infos, slots)

    episodes = [(k % len(GAMES), k) for k in range(5)]
    runner = BatchRunner(
        lambda: raw_env(games=GAMES, mode="general", max_steps=6), {**lineup, "navigator": _Reads()}, 2
    )
    records = runner.run(episodes, on_start=fixed_dialog)
    assert sorted(seen) == sorted(episodes) and len(records) == 5
