"""Seeds of an environment's random streams: the task's ``RandomState`` (dm_control's
``task.random``) and the sensors' ``Generator`` (noise and faulty readings).

``lrsel.load(..., seed=s)`` and ``reseed(env, s)`` accept the same seeds and give the same
streams, so re-seeding an environment restarts it as a freshly loaded one.
"""

from __future__ import annotations

import numpy as np

from lrsel.errors import UserError

Seed = int | np.integer | np.random.Generator | np.random.RandomState | None


def random_streams(seed: Seed) -> tuple[np.random.RandomState, np.random.Generator]:
    """(task random state, sensor generator) from ``seed``:

    * ``None``: fresh OS entropy for both;
    * an int s >= 0: ``RandomState(s)`` for the task (dm_control's convention) and
      ``default_rng(SeedSequence(s).spawn(1)[0])`` for the sensors, two independent streams;
    * a ``numpy.random.Generator``: 128 bits drawn from it (advancing it) seed both as an
      int does;
    * a ``numpy.random.RandomState``: the task uses it itself (as dm_control does) and the
      sensors are seeded with 128 bits drawn from it.
    """
    if isinstance(seed, np.random.RandomState):
        return seed, _sensor_generator(seed.randint(0, 2**32, size=4, dtype=np.uint32))
    if isinstance(seed, np.random.Generator):
        entropy = seed.integers(0, 2**32, size=4, dtype=np.uint32)
        return np.random.RandomState(entropy), _sensor_generator(entropy)
    if seed is None:
        return np.random.RandomState(), np.random.default_rng()
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0:
        return np.random.RandomState(_fit_32(int(seed))), _sensor_generator(int(seed))
    raise UserError(
        "seed must be None, an int >= 0, a numpy.random.Generator or a numpy.random.RandomState,"
        f" got {seed!r}"
    )


def _sensor_generator(entropy) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(entropy).spawn(1)[0])


def _fit_32(seed: int):
    """``RandomState`` takes ints below 2**32; a larger seed is given as its 32-bit words."""
    if seed < 2**32:
        return seed
    return np.array([(seed >> (32 * i)) & 0xFFFFFFFF for i in range(seed.bit_length() // 32 + 1)])


def reseed(env, seed: Seed) -> None:
    """Restart the random streams of a ``lrsel.load`` environment from ``seed``, exactly as
    ``lrsel.load(..., seed=seed)`` would have started them (the task's and every
    wrapper's; see ``lrsel.wrappers.EnvironmentWrapper.reseed``). The trial counter, and so
    the arm's start cycle, is left alone."""
    from lrsel.wrappers import EnvironmentWrapper

    task_random, sensor_rng = random_streams(seed)
    env.task.reseed(task_random)
    if isinstance(env, EnvironmentWrapper):
        env.reseed(sensor_rng)
