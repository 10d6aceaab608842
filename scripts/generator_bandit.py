"""The layout generator's object choice on a synthetic bandit: which object it settles on, and when.

The generator (``inferact.layout.generator``: the paper's [64, 16] MLPs, PPO step, entropy bonus) is updated
once per window on returns drawn from fixed per-object distributions instead of physics, so the question "does
the categorical follow how much better an object is, or only whether it is better?" is measured in seconds:

* ``--seats`` objects support the motion (mean return ``--seat-return``), the rest do not (``--other-return``);
* one seat ("forgiving") leads the others by ``--early-lead`` from the start, as a large seat that the
  untrained controller contacts more often;
* another ("completes") leads by ``--late-lead`` from window ``--switch`` on, as the seat on which the
  controller has learned the clip's end (the armchair cell's stand-up), while "forgiving" keeps its early lead;
* every sample's return has Gaussian noise of std ``--noise``.

For each setting (normalised advantages with the given entropy coefficients, then advantages in return
units), prints and writes (``--out``, JSON) the probabilities of "forgiving" and "completes" and the
categorical's entropy at a few windows. Example (the numbers of paper/protocol.md row 18):

    python scripts/generator_bandit.py --out results/layout_cpu/generator_bandit.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from inferact.layout import generator as gen
from inferact.layout.config import GeneratorConfig
from inferact.layout.dual import baseline_advantages


def object_means(args, late: bool) -> np.ndarray:
    """(N,) mean return per object: seats 0..S-1 (0 = forgiving, 1 = completes), the rest non-seats."""
    means = np.full(args.objects, args.other_return)
    means[:args.seats] = args.seat_return
    means[0] += args.early_lead
    if late:
        means[1] += args.late_lead
    return means


def run(args, config: GeneratorConfig, seed: int) -> dict:
    """Train the generator for ``args.windows`` windows; probabilities of objects 0 and 1 at the report points."""
    shape = gen.GeneratorShape(num_motions=1, num_slots=1, num_objects=args.objects)
    key = jax.random.PRNGKey(seed)
    key, k_init = jax.random.split(key)
    params = gen.init_generator(k_init, shape, config)
    opt = gen.optimizer(config)
    opt_state = opt.init(params)
    motion = jnp.zeros((args.envs,), jnp.int32)
    mask = jnp.ones((args.envs, 1))
    early, late = jnp.asarray(object_means(args, False)), jnp.asarray(object_means(args, True))

    @jax.jit
    def window(carry, w):
        params, opt_state, base, base_set, key = carry
        key, k_s, k_r = jax.random.split(key, 3)
        ids, u, logp = gen.sample(params, k_s, motion, shape, config)
        means = jnp.where(w >= args.switch, late, early)
        ret = means[ids[:, 0]] + args.noise * jax.random.normal(k_r, (args.envs,))
        adv, base, base_set = baseline_advantages(ret, jnp.zeros((args.envs,), jnp.int32), base, base_set,
                                                  config.baseline_rate, config.normalize_advantages)
        batch = {"motion": motion, "ids": ids, "u": u, "mask": mask, "old_logp": logp[:, 0], "adv": adv}
        params, opt_state, stats = gen.update(params, opt_state, batch, shape, config, opt)
        p = jax.nn.softmax(gen.object_logits(params, motion[:1], shape)[0, 0])
        return (params, opt_state, base, base_set, key), (p[0], p[1], stats["generator/entropy"])

    carry = (params, opt_state, jnp.zeros((1, 1)), jnp.zeros((1, 1)), key)
    _, (p0, p1, ent) = jax.lax.scan(window, carry, jnp.arange(args.windows))
    p0, p1, ent = (np.asarray(x) for x in (p0, p1, ent))
    marks = sorted({m for m in (args.switch - 1, args.switch + 50, args.switch + 150, args.windows - 1) if 0 <= m < args.windows})
    return {"p_forgiving": {int(m): float(p0[m]) for m in marks}, "p_completes": {int(m): float(p1[m]) for m in marks},
            "entropy": {int(m): float(ent[m]) for m in marks}}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--objects", type=int, default=32, help="catalogue size (the built-in catalogue: 32)")
    ap.add_argument("--seats", type=int, default=8, help="objects that support the motion")
    ap.add_argument("--envs", type=int, default=256, help="samples per window (the cpu preset's envs)")
    ap.add_argument("--windows", type=int, default=640, help="windows (an 80-minute armchair cell had 645)")
    ap.add_argument("--switch", type=int, default=300, help="window from which 'completes' leads")
    ap.add_argument("--seat-return", type=float, default=0.3)
    ap.add_argument("--other-return", type=float, default=0.15)
    ap.add_argument("--early-lead", type=float, default=0.03)
    ap.add_argument("--late-lead", type=float, default=0.15)
    ap.add_argument("--noise", type=float, default=0.15, help="std of one sample's return")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--normalised-coefs", default="0.05", help="entropy coefficients with unit-std advantages")
    ap.add_argument("--raw-coefs", default="0.01,0.02,0.05", help="entropy coefficients with advantages in return units")
    ap.add_argument("--out", default=None, help="write the results here as JSON")
    args = ap.parse_args(argv)
    if not (0 < args.seats <= args.objects and args.objects >= 2 and args.seats >= 2):
        ap.error("need 2 <= --seats <= --objects")
    settings = [("normalised", True, float(c)) for c in args.normalised_coefs.split(",") if c] + \
               [("return units", False, float(c)) for c in args.raw_coefs.split(",") if c]
    results = []
    for name, normalise, coef in settings:
        config = GeneratorConfig(entropy_coef=coef, normalize_advantages=normalise)
        runs = [run(args, config, seed) for seed in range(args.seeds)]
        row = {"advantages": name, "entropy_coef": coef, "seeds": runs}
        results.append(row)
        for key in ("p_forgiving", "p_completes", "entropy"):
            cells = "  ".join(f"w{m}: " + "/".join(f"{r[key][m]:.2f}" for r in runs) for m in runs[0][key])
            print(f"{name:>12} coef {coef:<5} {key:<12} {cells}")
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps({"args": vars(args), "results": results}, indent=1) + "\n")


if __name__ == "__main__":
    main()
