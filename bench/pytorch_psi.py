"""Psi, the UnderPressure network, timed in PyTorch: the other side of
`underfoot bench models --pytorch PYTHON`, which runs this script with PYTHON in
the same invocation as its own timings and prints the ratios between the two.

usage: pytorch_psi.py [--batch 64] [--frames 240] [--runs 3] [--threads N]
                      [--underpressure DIR]

Times, on random positions (uniform in [0, 1), as `underfoot bench models`):
  inference      the network in eval mode under torch.no_grad(), one batch;
  training step  forward in train mode (dropout on), the MSLE against random
                 targets, backward, one Adam step (lr 3e-5).
Each is run once to warm up, then `--runs` times; the best is reported. The
result is one JSON line on stdout (milliseconds, the torch version, threads,
parameters, which network).

The network is written here from the paper's description (the layers of
`models/src/network.rs`): four 1-D convolutions over time, kernel 7, padded by
replicating the first and last frames, with bias and ELU, channels
69 -> 128 -> 128 -> 256 -> 256; then per frame two fully connected layers of 256
with bias and ELU, each after a dropout of 0.2; a dropout and a fully connected
layer of 32 without bias; softplus. 1,005,184 parameters.

With `--underpressure DIR`, the network is instead `DeepNetwork()` from the
user's own checkout of the published code (its `models.py`, imported from DIR;
nothing of it is copied here), fed the same positions as frames x 23 x 3.
"""
import argparse
import json
import sys
import time


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--frames", type=int, default=240)
    p.add_argument("--runs", type=int, default=3)
    p.add_argument("--threads", type=int, default=0, help="0: PyTorch's default")
    p.add_argument("--underpressure", metavar="DIR", default=None)
    return p.parse_args(argv)


def build_network(torch, underpressure):
    """The network, and what it is, for the report."""
    nn = torch.nn
    if underpressure is not None:
        sys.path.insert(0, underpressure)
        from models import DeepNetwork  # the user's checkout

        return DeepNetwork(), "DeepNetwork of the checkout at " + underpressure

    class Psi(nn.Module):
        def __init__(self, channels=(69, 128, 128, 256, 256), hidden=256, outputs=32):
            super().__init__()
            self.convs = nn.ModuleList(
                nn.Conv1d(a, b, 7, padding=3, padding_mode="replicate")
                for a, b in zip(channels[:-1], channels[1:])
            )
            self.hidden = nn.ModuleList(
                [nn.Linear(channels[-1], hidden), nn.Linear(hidden, hidden)]
            )
            self.out = nn.Linear(hidden, outputs, bias=False)
            self.drop = nn.Dropout(0.2)
            self.elu = nn.ELU()
            self.softplus = nn.Softplus()

        def forward(self, positions):  # batch x frames x 69
            x = positions.transpose(1, 2)  # batch x 69 x frames
            for conv in self.convs:
                x = self.elu(conv(x))
            x = x.transpose(1, 2)  # batch x frames x 256
            for fc in self.hidden:
                x = self.elu(fc(self.drop(x)))
            return self.softplus(self.out(self.drop(x)))

    return Psi(), "written from the paper (bench/pytorch_psi.py)"


def msle(estimated, measured):
    return (estimated.log1p() - measured.log1p()).pow(2).mean()


def best_ms(runs, f):
    f()  # warm-up: allocator, thread pool
    best = float("inf")
    for _ in range(max(runs, 1)):
        t = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t)
    return 1e3 * best


def main(argv):
    args = parse_args(argv)
    import torch

    if args.threads > 0:
        torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    net, network = build_network(torch, args.underpressure)
    shape = [args.batch, args.frames, 69]
    if args.underpressure is not None:
        shape = [args.batch, args.frames, 23, 3]
    x = torch.rand(shape)

    def infer():
        net.eval()
        with torch.no_grad():
            y = net(x)
        return float(y.sum())

    inference_ms = best_ms(args.runs, infer)

    with torch.no_grad():
        target = torch.rand(net(x).shape)
    optim = torch.optim.Adam(net.parameters(), lr=3e-5)

    def step():
        net.train()
        optim.zero_grad()
        loss = msle(net(x), target)
        loss.backward()
        optim.step()

    train_step_ms = best_ms(args.runs, step)
    print(
        json.dumps(
            {
                "torch": torch.__version__,
                "threads": torch.get_num_threads(),
                "network": network,
                "parameters": sum(p.numel() for p in net.parameters()),
                "batch": args.batch,
                "frames": args.frames,
                "runs": args.runs,
                "inference_ms": inference_ms,
                "train_step_ms": train_step_ms,
            }
        )
    )


if __name__ == "__main__":
    main(sys.argv[1:])
