"""The representation dataset: batched expert rollouts, stored compactly, rendered on demand.

Generate (GPU: `experiments/generate_dataset.py`; library: `generate.generate`):

  cfg = data.GenerateConfig(num_episodes=1700, episode_length=600, noise=0.1, seed=0)
  data.generate_dataset("runs/dataset", cfg, num_envs=1024, impl="auto")   # resumable

Every episode is driven by the lift, stack or push expert (cycled), with a behaviour drawn per
episode (`generate.MODES`: full, reach (stops there), grasp (stops holding), drop (opens once
mid-carry, then recovers), random (smoothed random actions)), Gaussian action noise and, for some,
permuted cube roles (yellow or blue as the expert's "green").

On disk (`shards`): `manifest.json` (config, counts, per-shard sha256) and `shard_%05d.npz` files of
whole episodes with, per step, qpos f32[30], qvel f32[27], action f32[5], rewards f32[8] (all tasks,
`REWARD_NAMES`), cube_pos f32[3, 3], cube_quat f32[3, 4], tcp_pos f32[3], tcp_quat f32[4],
gripper f32 (opening, m), phase i8, episode i32, step i32; per episode ep_id, ep_domain, ep_mode,
ep_perm, ep_noise, ep_valid. No images: they are re-rendered from qpos.

Read:

  ds = data.Dataset(dataset_dir)       # verifies every shard; CorruptShardError names a bad one
  src = data.FrameSource(ds, batch_size=64, cameras=("front_left", "front_right"),
                         image_size=64, seed=0, split="train")
  b = next(src)
    # b['images']          u8[B, H, W, 3]   jax array, rendered on the device from qpos
    # b['factors']         f32[B, 29]       FACTOR_NAMES: cube xyz, cube quats, TCP pose, gripper
    # b['segmentation']    i32[B, H, W]     SEGMENT_NAMES: 0 background, 1-3 cubes, 4 robot
    # b['object_centres']  f32[B, 3, 2]     cube centres in pixels (x, y); b['object_visible']
    # b['camera'], b['episode'], b['step'] i32[B]; b['rewards'] f32[B, 8]
  pairs = data.FrameSource(ds, batch_size=32, pairs=True, seed=0)   # Transporter
  p = next(pairs)
    # p['source'], p['target'] u8[B, H, W, 3]: two steps of one episode, one camera;
    # p['factors'] (source), p['target_factors'], p['episode'], p['source_step'], p['target_step']

Splits by episode id (id % 20: 18 eval, 19 test, others train). The representation trainer's hook
is `data.representation_source(dataset_dir, camera=, image_size=, batch_size=, pairs=, seed=,
split=)`. Each frame's camera is drawn uniformly from `cameras`; sampling is deterministic given
the seed (epochs are permutations of the split's steps).

Export rendered frames to plain arrays: `data.export_images(dataset_dir, "frames.npz", ...)`.
Coverage PNG (cube position, gripper opening and lifted-step histograms):
`data.coverage.summarise(dataset_dir, png_path)`.
"""

from repmatters.data import coverage
from repmatters.data import export
from repmatters.data import generate
from repmatters.data import reader
from repmatters.data import shards
from repmatters.data import states
from repmatters.data.export import export_images
from repmatters.data.generate import GenerateConfig
from repmatters.data.generate import MODES
from repmatters.data.generate import generate as generate_dataset
from repmatters.data.reader import Dataset
from repmatters.data.reader import FrameSource
from repmatters.data.reader import open_dataset
from repmatters.data.reader import representation_source
from repmatters.data.shards import CorruptShardError
from repmatters.data.states import FACTOR_NAMES
from repmatters.data.states import REWARD_NAMES
from repmatters.data.states import SEGMENT_NAMES
