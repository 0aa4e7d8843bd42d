"""A short PPO run on R2R with Stable-Baselines3 (graph only: no images).

    pip install "spatialnav[rl]"
    SPATIALNAV_DATA=/path/to/data python examples/ppo_r2r.py --timesteps 2048 --n-envs 4

Stable-Baselines3 has no ``Text`` space, so ``spatialnav.NumericObservation`` turns the
instruction into token ids; every other entry (``candidates``, ``candidate_mask``, ``pose``) is a
``Box`` or ``MultiBinary`` that ``MultiInputPolicy`` flattens and concatenates itself, so no
``FlattenObservation`` is needed. Action 0 is STOP, ``k`` moves to candidate ``k - 1``; a padded
slot stays put. A real agent would embed the tokens (a custom features extractor); this one
only shows the plumbing.
"""

import argparse
import sys

import gymnasium as gym
import spatialnav

try:
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
except ModuleNotFoundError as e:
    # Stable-Baselines3 (with PyTorch) is the `rl` extra, not a dependency of spatialnav.
    if e.name is None or e.name.split(".")[0] not in ("stable_baselines3", "torch"):
        raise
    sys.exit(f'ppo_r2r.py needs Stable-Baselines3 (no module {e.name!r}): pip install "spatialnav[rl]"')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--timesteps", type=int, default=2048)
    parser.add_argument("--n-envs", type=int, default=4)
    parser.add_argument("--split", default="val_unseen")
    parser.add_argument("--data-dir", default=None, help="default: SPATIALNAV_DATA")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    # One vocabulary for every sub-env, built once from the split's instructions.
    world = spatialnav.World("r2r", args.split, args.data_dir)
    vocabulary = spatialnav.Vocabulary.from_texts(world.instructions())
    venv = make_vec_env(
        lambda: spatialnav.NumericObservation(
            gym.make("SpatialNav/R2R-v0", world=world), vocabulary=vocabulary
        ),
        n_envs=args.n_envs,
        seed=args.seed,
    )
    n_steps = max(16, args.timesteps // args.n_envs)
    model = PPO("MultiInputPolicy", venv, n_steps=n_steps, batch_size=64, seed=args.seed, verbose=1)
    model.learn(total_timesteps=args.timesteps)

    # Greedy evaluation on a few episodes of the same split.
    env = spatialnav.NumericObservation(gym.make("SpatialNav/R2R-v0", world=world), vocabulary=vocabulary)
    successes, episodes = 0, 20
    for episode in range(episodes):
        obs, info = env.reset(seed=args.seed + episode)
        done = False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(int(action))
            done = terminated or truncated
        successes += info["goal_distance"] < 3.0 and terminated
    print(f"success (stopped within 3 m) on {episodes} {args.split} episodes: {successes / episodes:.0%}")


if __name__ == "__main__":
    main()
