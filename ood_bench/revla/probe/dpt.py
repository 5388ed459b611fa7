"""A small DPT-style head (Ranftl et al. 2021) on frozen patch features: the probe's non-linear variant.

Four blocks' token maps are projected to ``CHANNELS`` (1x1 convolutions) and reassembled at 1x, 1/2, 1/4 and
1/8 of the patch grid (DPT's 4x ... 1/2, two octaves coarser, so that it trains in a minute or two on a CPU);
fusion blocks (residual convolution units) merge them from the coarsest up, and the head upsamples twice, to 4x
the grid, and predicts log-depth there. Trained with Adam on the masked L1 loss of log-depth for a fixed number of
steps, batches drawn from a generator of fixed seed: the same features give the same head.
"""

from __future__ import annotations

import numpy as np

CHANNELS = 32
LEARNING_RATE = 1e-3
WEIGHT_DECAY = 1e-4


def _modules():
    import torch
    from torch import nn
    from torch.nn import functional

    class ResidualUnit(nn.Module):
        def __init__(self, c):
            super().__init__()
            self.conv1, self.conv2 = nn.Conv2d(c, c, 3, padding=1), nn.Conv2d(c, c, 3, padding=1)

        def forward(self, x):
            return x + self.conv2(functional.relu(self.conv1(functional.relu(x))))

    class Fusion(nn.Module):
        def __init__(self, c):
            super().__init__()
            self.skip, self.out = ResidualUnit(c), ResidualUnit(c)

        def forward(self, x, skip=None):
            if skip is not None:
                x = x + self.skip(skip)
            return self.out(x)

    class DPTHead(nn.Module):
        def __init__(self, dim, c=CHANNELS):
            super().__init__()
            self.project = nn.ModuleList([nn.Conv2d(dim, c, 1) for _ in range(4)])
            down = dict(kernel_size=3, stride=2, padding=1)
            self.resample = nn.ModuleList([nn.Identity(), nn.Conv2d(c, c, **down),
                                           nn.Sequential(nn.Conv2d(c, c, **down), nn.Conv2d(c, c, **down)),
                                           nn.Sequential(*[nn.Conv2d(c, c, **down) for _ in range(3)])])
            self.fuse = nn.ModuleList([Fusion(c) for _ in range(4)])
            self.up1 = nn.Sequential(nn.Conv2d(c, c // 2, 3, padding=1), nn.ReLU())
            self.up2 = nn.Sequential(nn.Conv2d(c // 2, c // 4, 3, padding=1), nn.ReLU(), nn.Conv2d(c // 4, 1, 1))

        def forward(self, features):  # (B, 4, D, rows, cols) -> (B, 4 rows, 4 cols)
            rows, cols = features.shape[-2:]
            maps = [r(p(features[:, i])) for i, (p, r) in enumerate(zip(self.project, self.resample))]
            x = self.fuse[3](maps[3])
            for level in (2, 1, 0):
                x = functional.interpolate(x, size=maps[level].shape[-2:], mode="bilinear", align_corners=False)
                x = self.fuse[level](x, maps[level])
            x = functional.interpolate(self.up1(x), size=(2 * rows, 2 * cols), mode="bilinear", align_corners=False)
            x = functional.interpolate(x, size=(4 * rows, 4 * cols), mode="bilinear", align_corners=False)
            return self.up2(x)[:, 0]

    return torch, DPTHead


def train_dpt(train_features: np.ndarray, train_targets: np.ndarray, train_valid: np.ndarray, steps: int,
              seed: int, batch_size: int = 8, device: str = "cpu", progress: bool = True):
    """Fit a head on (N, 4, rows, cols, D) features and (N, 4 rows, 4 cols) log-depth targets (``train_valid``
    masks the cells with depth); returns ``predict(features) -> log-depth`` and the training log."""
    from tqdm import tqdm

    torch, DPTHead = _modules()
    torch.manual_seed(seed)
    device = torch.device(device)
    x = torch.from_numpy(np.ascontiguousarray(train_features, dtype=np.float32)).permute(0, 1, 4, 2, 3)
    mean = x.mean(dim=(0, 1, 3, 4), keepdim=True)
    std = x.std(dim=(0, 1, 3, 4), keepdim=True).clamp_min(1e-6)
    x = (x - mean) / std
    y = torch.from_numpy(np.asarray(train_targets, np.float32))
    mask = torch.from_numpy(np.asarray(train_valid, bool))
    offset = float(y[mask].mean())
    head = DPTHead(x.shape[2]).to(device)
    optimizer = torch.optim.AdamW(head.parameters(), lr=LEARNING_RATE, weight_decay=WEIGHT_DECAY)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, steps)
    generator = torch.Generator().manual_seed(seed)
    log = []
    for step in tqdm(range(steps), desc="DPT head", unit="step", disable=not progress):
        rows = torch.randint(len(x), (min(batch_size, len(x)),), generator=generator)
        predicted = head(x[rows].to(device)) + offset
        m = mask[rows].to(device)
        loss = (predicted - y[rows].to(device)).abs()[m].mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        schedule.step()
        if step % 50 == 0 or step == steps - 1:
            log.append((step, round(float(loss.detach()), 5)))
    head.eval()

    def predict(features: np.ndarray) -> np.ndarray:
        out = []
        with torch.inference_mode():
            for start in range(0, len(features), batch_size):
                part = torch.from_numpy(np.ascontiguousarray(features[start:start + batch_size], np.float32))
                part = (part.permute(0, 1, 4, 2, 3) - mean) / std
                out.append((head(part.to(device)) + offset).cpu().numpy())
        return np.concatenate(out)

    return predict, log
