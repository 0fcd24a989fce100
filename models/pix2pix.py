"""What caricNet (models/caricnet/train.py) and detailNet (models/detailnet/train.py)
share: pix2pix (Isola et al. 2017) scaled for CPU -- a 3-level U-Net generator, a
PatchGAN discriminator, the conditional-GAN + L1 update (paper Eq. 1-2), and the
checkpoint both resume from.

The training scripts import it with `models/` on sys.path; layer names and
registration order are what their checkpoints were saved with.
"""

import os

import torch
import torch.nn as nn
import torch.nn.functional as F


def conv(cin, cout, k=3, stride=1):
    return nn.Conv2d(cin, cout, k, stride=stride, padding=k // 2)


class Block(nn.Module):
    """Two conv + BatchNorm + LeakyReLU(0.2): one U-Net level."""

    def __init__(self, cin, cout):
        super().__init__()
        self.net = nn.Sequential(conv(cin, cout), nn.BatchNorm2d(cout), nn.LeakyReLU(0.2, True),
                                 conv(cout, cout), nn.BatchNorm2d(cout), nn.LeakyReLU(0.2, True))

    def forward(self, x):
        return self.net(x)


class UNet(nn.Module):
    """A generator's 3-level U-Net (max-pool down, nearest up, skip connections),
    then a 1x1 conv to the output channels. A subclass registers its own layers
    first, then calls `build_unet` (so their parameters come first, as saved)."""

    def build_unet(self, cin, cout, base):
        self.e1, self.e2, self.e3 = Block(cin, base), Block(base, 2 * base), Block(2 * base, 4 * base)
        self.mid = Block(4 * base, 4 * base)
        self.d3, self.d2, self.d1 = Block(8 * base, 2 * base), Block(4 * base, base), Block(2 * base, base)
        self.out = nn.Conv2d(base, cout, 1)

    def unet(self, x):
        """x (B, cin, H, W), H and W multiples of 8 -> (B, cout, H, W)."""
        e1 = self.e1(x)
        e2 = self.e2(F.max_pool2d(e1, 2))
        e3 = self.e3(F.max_pool2d(e2, 2))
        m = self.mid(F.max_pool2d(e3, 2))
        up = lambda t: F.interpolate(t, scale_factor=2, mode="nearest")
        d3 = self.d3(torch.cat([up(m), e3], 1))
        d2 = self.d2(torch.cat([up(d3), e2], 1))
        d1 = self.d1(torch.cat([up(d2), e1], 1))
        return self.out(d1)


class PatchGAN(nn.Module):
    """70x70-style PatchGAN: three stride-2 convs, one verdict per 8x8 block of the
    input (8x8 verdicts on a 64² map, 16x16 on a 128² patch)."""

    def __init__(self, cin, base=32):
        super().__init__()
        self.net = nn.Sequential(
            nn.Conv2d(cin, base, 4, 2, 1), nn.LeakyReLU(0.2, True),
            nn.Conv2d(base, 2 * base, 4, 2, 1), nn.BatchNorm2d(2 * base), nn.LeakyReLU(0.2, True),
            nn.Conv2d(2 * base, 4 * base, 4, 2, 1), nn.BatchNorm2d(4 * base), nn.LeakyReLU(0.2, True),
            nn.Conv2d(4 * base, 1, 3, 1, 1))

    def forward(self, x):
        return self.net(x)


def autocast(bf16):
    """bfloat16 autocast on the CPU (a no-op when not bf16)."""
    return torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16)


def optimizers(gen, disc, lr):
    """pix2pix's Adam for the generator and the discriminator."""
    return (torch.optim.Adam(gen.parameters(), lr=lr, betas=(0.5, 0.999)),
            torch.optim.Adam(disc.parameters(), lr=lr, betas=(0.5, 0.999)))


_bce = nn.BCEWithLogitsLoss()


def gan_step(disc, opt_g, opt_d, cond, real, fake, l1, l1_weight, bf16):
    """One update: the discriminator on (cond, real) against (cond, fake), then the
    generator to fool it plus `l1_weight` * `l1` (a loss tensor from `fake`, which
    the caller computed with grad). Returns the losses as floats: l1, gan, d."""
    with autocast(bf16):
        d_real = disc(torch.cat([cond, real], 1)).float()
        d_fake = disc(torch.cat([cond, fake.detach()], 1)).float()
    loss_d = 0.5 * (_bce(d_real, torch.ones_like(d_real)) + _bce(d_fake, torch.zeros_like(d_fake)))
    opt_d.zero_grad(); loss_d.backward(); opt_d.step()
    with autocast(bf16):
        d_fake = disc(torch.cat([cond, fake], 1)).float()
    loss_gan = _bce(d_fake, torch.ones_like(d_fake))
    loss_g = loss_gan + l1_weight * l1
    opt_g.zero_grad(); loss_g.backward(); opt_g.step()
    return {"l1": l1.item(), "gan": loss_gan.item(), "d": loss_d.item()}


def save_checkpoint(path, gen, disc, opt_g, opt_d, **progress):
    """Both networks, both optimizers and `progress` (history, epoch or step, seconds)."""
    torch.save({"gen": gen.state_dict(), "disc": disc.state_dict(), "opt_g": opt_g.state_dict(),
                "opt_d": opt_d.state_dict(), **progress}, path)


def load_checkpoint(path, gen, disc, opt_g, opt_d):
    """Restores what `save_checkpoint` wrote at `path` and returns the whole saved
    dict, or None when there is none."""
    if not os.path.exists(path):
        return None
    state = torch.load(path, weights_only=False)
    gen.load_state_dict(state["gen"]); disc.load_state_dict(state["disc"])
    opt_g.load_state_dict(state["opt_g"]); opt_d.load_state_dict(state["opt_d"])
    return state
