"""How much of the road texture the trained autoencoder keeps, against PCA on the same images.

Needs the default preset's autoencoder outputs (`snakemake -j2 autoencoder`), read from the working
directory: run it from the repo root, or from a copy kept by `pipeline_wall.py --keep`. Prints the
autoencoder's validation PSNR and that of a k-component PCA (fitted on the training shards) for several k.
Run: python benchmarks/autoencoder_vs_pca.py   (or: cd <copy> && python <repo>/benchmarks/autoencoder_vs_pca.py)
"""

import numpy as np

from roadsense import paths
from roadsense.io import read_json
from roadsense.vision.shards import ShardDataset


def flat(ds: ShardDataset) -> np.ndarray:
    return np.stack([ds[i][0] for i in range(len(ds))]).reshape(len(ds), -1).astype(np.float32) / 255.0


def main() -> None:
    train, val = flat(ShardDataset(paths.AUG_TRAIN)), flat(ShardDataset(paths.AUG_VAL))
    mean = train.mean(0)
    _, _, vt = np.linalg.svd(train - mean, full_matrices=False)
    psnr = lambda r: -10 * np.log10(((r - val) ** 2).mean())  # noqa: E731
    print(f"autoencoder (results): val PSNR {read_json(paths.AE_METRICS)['val_psnr_db']:.2f} dB")
    print(f"mean image only:       val PSNR {psnr(mean):.2f} dB")
    for k in (16, 64, 256, 1024, 2048):   # 2048 = the default hidden size
        p = vt[:k]
        print(f"PCA, {k:4d} components: val PSNR {psnr((val - mean) @ p.T @ p + mean):.2f} dB")


if __name__ == "__main__":
    main()
