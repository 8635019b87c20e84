"""Peak memory of the vision stages at the paper's size (40 000 x 228 x 228 x 3 augmented images).

Runs the real `roadsense images` and `roadsense augment` stages with preset=paper in a temp copy and
prints each one's wall time and peak RSS; then the autoencoder's PCA-staircase start from
autoencoder.init_samples images and three training steps (batch 128, hidden 512) on the paper-size shards. The CNN at full width is not stepped here: on a CPU one batch of 128 takes
minutes; on a GPU its activations live in device memory. Needs ~13 GB free disk.
Run: python benchmarks/paper_memory.py
"""

import json
import subprocess
import time

from roadsense.testing import BIN, project_env, temp_project

PEAK = ("import resource, subprocess, sys; rc = subprocess.run(sys.argv[1:]).returncode; "
        "print('PEAK_KB', resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss); sys.exit(rc)")

AE_STEPS = """
import resource, time, numpy as np, torch
from roadsense import config, paths
from roadsense.vision.autoencoder import TiedAutoencoder, ae_loss
from roadsense.vision.shards import ShardDataset
from roadsense.vision.torch_utils import to_tensor
cfg = config.load(["preset=paper"])
train = ShardDataset(paths.AUG_TRAIN)
h, w, c = train.image_shape
model = TiedAutoencoder(h * w * c, cfg.autoencoder.hidden, init_seed=0)
t0 = time.time()
pick = np.sort(np.random.default_rng(0).permutation(len(train))[: cfg.autoencoder.init_samples])
coded = model.init_pca_staircase(to_tensor(np.stack([train[int(i)][0] for i in pick]), "cpu"))
print(f"AE start from {len(pick)} images ({coded} directions): {time.time() - t0:.1f} s")
opt = torch.optim.Adam(model.parameters(), lr=cfg.autoencoder.lr)
t0 = time.time()
for k, (xb, _) in enumerate(train.batches(cfg.autoencoder.batch_size, shuffle=True, seed=0)):
    x = to_tensor(xb, torch.device("cpu"))
    loss = ae_loss(model, x, model(x), cfg.autoencoder.weight_decay)
    opt.zero_grad(); loss.backward(); opt.step()
    if k == 2:
        break
print(f"AE 3 steps: {time.time() - t0:.1f} s")
"""


def measured(cmd, cwd, env):
    env_cmd = [str(BIN / "python"), "-c", PEAK, *cmd]
    t0 = time.perf_counter()
    out = subprocess.run(env_cmd, cwd=cwd, capture_output=True, text=True,
                         env=project_env(cwd, {**env, "ROADSENSE_THREADS": "2"}))
    wall = time.perf_counter() - t0
    if out.returncode:
        raise SystemExit(out.stdout[-2000:] + out.stderr[-2000:])
    peak_kb = int(out.stdout.split("PEAK_KB")[-1])
    print(f"{' '.join(cmd[:3]):40s} wall {wall:7.1f} s   peak RSS {peak_kb / 1024:7.0f} MB", flush=True)
    return out.stdout


def main() -> None:
    with temp_project("roadsense-paper-") as (project, env):
        measured(["roadsense", "images", "preset=paper"], project, env)
        measured(["roadsense", "augment", "preset=paper"], project, env)
        index = json.loads((project / "results/vision/augmented/train/index.json").read_text())
        size = sum(p.stat().st_size for p in (project / "results/vision/augmented").rglob("*.npy"))
        print(f"augmented set: {index['n']} train images of {index['image_shape']}, {size / 2**30:.2f} GiB on disk "
              "(train + val)")
        print(measured([str(BIN / "python"), "-c", AE_STEPS], project, env).split("PEAK_KB")[0].strip())


if __name__ == "__main__":
    main()
