"""Procedural object library: a parametric family with structural variants for each of the 13 categories.

Each generator draws its proportions from the ``numpy.random.Generator`` it is given (so an object is a
pure function of its seed), builds labelled parts with :class:`~bakgrasp.objects.builder.PartBuilder`
and returns a watertight mesh with a part id on every face.  Sizes here are nominal metres; ingest
rescales every object to a size drawn from its category's real-world range (``bakgrasp.catalog``).

Variants (``bakgrasp.catalog.VARIANTS``):

========== =====================================================
bottle     wine (long neck), water (short neck), square (flask)
can        soda, slim, food (wide, ribbed), tuna (squat, ribbed), tapered (stackable),
           oval (sardine / ham tin), aerosol (domed, capped)
mug        round / square / D handle; straight or tapered body
wine_glass tulip, flute, coupe
knife      chef, paring, bread, cleaver, fillet
scissors   symmetric rings, asymmetric loops, kitchen
screwdriver flat, phillips, stubby
pan        frying (long handle), saucepan (long, deep), paella (two loop handles)
spatula    flat, slotted, turner (angled head)
spoon      tea, table, soup
fork       three_tine, four_tine, salad (wide)
hammer     claw, ball_peen, mallet
pen        click, capped, marker, pencil (hexagonal), highlighter (flat, chisel tip)
========== =====================================================
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import trimesh

from ..catalog import VARIANTS
from .builder import PartBuilder, box, chain, cylinder, ellipse, ellipsoid, extrude, revolve, rounded_rect, section


@dataclass
class Generated:
    mesh: trimesh.Trimesh
    face_part: np.ndarray
    variant: str
    params: dict = field(default_factory=dict)


Gen = Callable[[np.random.Generator, str], Generated]
GENERATORS: dict[str, Gen] = {}


def register(category: str) -> Callable[[Gen], Gen]:
    """The generator of ``category``: it builds each of the catalog's variants of it."""

    def deco(fn: Gen) -> Gen:
        GENERATORS[category] = fn
        return fn

    return deco


def generate(category: str, rng: np.random.Generator, variant: str | None = None) -> Generated:
    """One object of ``category``; the variant is drawn from ``rng`` unless given."""
    if category not in GENERATORS:
        raise KeyError(f"no procedural generator for category {category!r} (have: {', '.join(GENERATORS)})")
    variants = VARIANTS[category]
    if variant is None:
        variant = variants[int(rng.integers(len(variants)))]
    elif variant not in variants:
        raise KeyError(f"{category}: unknown variant {variant!r} (variants: {', '.join(variants)})")
    return GENERATORS[category](rng, variant)


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


# ---------------------------------------------------------------- containers (revolved along z)


@register("bottle")
def bottle(rng: np.random.Generator, variant: str) -> Generated:
    b = PartBuilder("bottle")
    R = _u(rng, 0.030, 0.045)
    H = _u(rng, 0.14, 0.20) if variant != "water" else _u(rng, 0.15, 0.19)
    rn = R * _u(rng, 0.30, 0.40)
    shoulder = R * (_u(rng, 1.2, 2.2) if variant == "wine" else _u(rng, 0.5, 0.9))
    neck = _u(rng, 0.06, 0.09) if variant == "wine" else _u(rng, 0.015, 0.03)
    if variant == "square":
        w = 2 * R * _u(rng, 0.8, 0.95)
        body = extrude(rounded_rect(w, w * _u(rng, 0.6, 1.0), R * 0.3), H, center=False)
        # the shoulder: hull of the body's top and the neck's base circle
        top = extrude(rounded_rect(w, w * 0.6, R * 0.3), 1e-3, center=False).translate((0, 0, H - 1e-3))
        ring = cylinder(rn, 1e-3).translate((0, 0, H + shoulder))
        b.add("body", body).add("body", (top + ring).hull())
    else:
        prof = [(0, 0), (R * 0.92, 0), (R, 0.006), (R, H)]
        for t in np.linspace(0.15, 1.0, 6):  # smooth shoulder R → rn
            prof.append((rn + (R - rn) * 0.5 * (1 + np.cos(np.pi * t)), H + shoulder * t))
        prof.append((0, H + shoulder))
        b.add("body", revolve(prof))
    z0 = H + shoulder
    b.add("neck", cylinder(rn, neck + 0.002).translate((0, 0, z0 - 0.002)))
    rc = rn * _u(rng, 1.05, 1.25)
    hc = _u(rng, 0.012, 0.025)
    b.add("cap", cylinder(rc, hc).translate((0, 0, z0 + neck)))
    # the top of the shoulder is the opening area too: relabel the last 15% of the shoulder as neck
    mesh, lab = b.build(b.band("neck", 2, lo=H + 0.85 * shoulder, only=("body",)))
    return Generated(mesh, lab, variant, dict(radius=R, height=z0 + neck + hc))


@register("can")
def can(rng: np.random.Generator, variant: str) -> Generated:
    """Revolved cans.  The body's aspect (height / diameter) spans 0.3 (tuna) to 3.3 (slim); the necked
    top's depth and the food can's ribs are drawn too, and the tapered (stackable) can narrows towards its
    base; the oval (sardine, ham) can is an extruded rounded rectangle with a rim — drawn so that a test can
    is not a resized copy of a training can."""
    b = PartBuilder("can")
    if variant == "oval":
        w, H = _u(rng, 0.08, 0.12), _u(rng, 0.025, 0.06)
        d = w * _u(rng, 0.45, 0.75)
        r = d * _u(rng, 0.15, 0.5)
        rim = min(0.004, 0.15 * H)
        b.add("body", extrude(rounded_rect(w, d, r), H - rim, center=False))
        b.add(
            "body", extrude(rounded_rect(w + 0.004, d + 0.004, r + 0.002), rim, center=False).translate((0, 0, H - rim))
        )
        mesh, lab = b.build(chain(b.band("bottom", 2, hi=0.12 * H), b.band("top", 2, lo=0.85 * H)))
        return Generated(mesh, lab, variant, dict(width=w, height=H))
    if variant == "aerosol":  # a domed shoulder and a narrower cap
        R, H = _u(rng, 0.022, 0.034), _u(rng, 0.11, 0.19)
        dome, rc = R * _u(rng, 0.25, 0.6), R * _u(rng, 0.6, 0.95)
        hc = _u(rng, 0.02, 0.045)
        prof = [(0, 0.002), (R * 0.8, 0), (R, 0.004), (R, H)]
        for t in np.linspace(0.2, 1.0, 5):
            prof.append((R - (R - rc * 0.9) * t**2, H + dome * np.sin(t * np.pi / 2)))
        prof.append((0, H + dome))
        b.add("body", revolve(prof))
        b.add("top", cylinder(rc, hc).translate((0, 0, H + dome * 0.8)))
        mesh, lab = b.build(b.band("bottom", 2, hi=0.08 * H))
        return Generated(mesh, lab, variant, dict(radius=R, height=H + dome * 0.8 + hc))
    R, H = {
        "soda": (_u(rng, 0.028, 0.036), _u(rng, 0.10, 0.14)),
        "slim": (_u(rng, 0.022, 0.030), _u(rng, 0.13, 0.20)),
        "food": (_u(rng, 0.036, 0.050), _u(rng, 0.07, 0.13)),
        "tuna": (_u(rng, 0.040, 0.050), _u(rng, 0.03, 0.055)),
        "tapered": (_u(rng, 0.035, 0.045), _u(rng, 0.08, 0.12)),
    }[variant]
    beverage = variant in ("soda", "slim")
    neck = R * (_u(rng, 0.74, 0.88) if beverage else 0.96)
    z_neck = H * (_u(rng, 0.82, 0.93) if beverage else 0.96)
    r_base = R * (_u(rng, 0.72, 0.85) if variant == "tapered" else 1.0)
    lip = min(0.004, 0.1 * H)
    prof = [(0, 0.002), (r_base * 0.75, 0), (r_base * 0.95, lip * 0.5), (r_base, lip)]
    if variant in ("food", "tuna"):  # ribbed wall
        depth = _u(rng, 0.95, 0.98)
        z0, z1 = lip + 0.008, z_neck - 0.008
        n = min(int(rng.integers(3, 12)), int((z1 - z0) / 0.009) + 1)  # ribs 9 mm apart at least
        for z in np.linspace(z0, z1, max(n, 1)):
            prof += [(R, z - 0.004), (R * depth, z), (R, z + 0.004)]
    prof += [(R, z_neck), (neck, H * 0.975), (neck, H), (neck * 0.92, H), (neck * 0.92, H - 0.003), (0, H - 0.003)]
    b.add("body", revolve(prof))
    mesh, lab = b.build(chain(b.band("bottom", 2, hi=0.08 * H), b.band("top", 2, lo=0.88 * H)))
    return Generated(mesh, lab, variant, dict(radius=R, height=H))


@register("mug")
def mug(rng: np.random.Generator, variant: str) -> Generated:
    b = PartBuilder("mug")
    R = _u(rng, 0.035, 0.045)
    H = _u(rng, 0.085, 0.11)
    t = _u(rng, 0.004, 0.007)
    Rtop = R * (_u(rng, 1.08, 1.2) if variant == "tapered_round" else 1.0)
    b.add("body", cylinder(R, H, Rtop, segments=40))
    b.cut("body", cylinder(R - t, H, Rtop - t, segments=40).translate((0, 0, _u(rng, 0.006, 0.01))))
    hz = H * _u(rng, 0.42, 0.55)
    span = H * _u(rng, 0.55, 0.7)  # vertical extent of the handle
    reach = _u(rng, 0.022, 0.032)
    w = _u(rng, 0.006, 0.010)  # handle bar thickness
    x0 = R - t * 0.5  # handle ends sit in the wall
    if variant in ("round", "tapered_round"):
        rr = span / 2
        tube = section(ellipse(w / 2, w * 0.7, 16, center=(rr, 0))).revolve(24, 180.0)
        handle = tube.rotate((0, 0, -90)).rotate((90, 0, 0)).scale((reach / rr + 0.3, 1, 1))
        b.add("handle", handle.translate((x0, 0, hz)))
    else:
        if variant == "square":
            outer = rounded_rect(reach + w, span + w, w * 0.6)
            inner = rounded_rect(reach - w, span - w, w * 0.3)
            shape = section(outer) - section(inner)
            shape = shape.translate(((reach + w) / 2, 0))
        else:  # D: straight inner side on the mug, rounded outside
            outer = ellipse(reach + w / 2, span / 2 + w / 2, 40, -np.pi / 2, np.pi / 2)
            inner = ellipse(reach - w / 2, span / 2 - w / 2, 40, -np.pi / 2, np.pi / 2)
            shape = section(np.vstack([outer, [(0, span / 2 + w / 2)], [(0, -span / 2 - w / 2)]])) - section(
                np.vstack([inner, [(w * 0.3, span / 2 - w / 2)], [(w * 0.3, -span / 2 + w / 2)]])
            )
        slab = extrude(shape, w * 1.4).rotate((90, 0, 0))  # the (x, y) shape into the x–z plane
        b.add("handle", slab.translate((x0 - w * 0.5, 0, hz)))
    rim = H - max(0.1 * H, 1.5 * t)
    mesh, lab = b.build(b.band("rim", 2, lo=rim, only=("body",)))
    return Generated(mesh, lab, variant, dict(radius=R, height=H, wall=t))


@register("wine_glass")
def wine_glass(rng: np.random.Generator, variant: str) -> Generated:
    b = PartBuilder("wine_glass")
    rb = _u(rng, 0.03, 0.04)
    tb = _u(rng, 0.003, 0.006)
    b.add("base", revolve([(0, 0), (rb, 0), (rb, tb * 0.6), (rb * 0.3, tb), (0, tb)]))
    rs = _u(rng, 0.0035, 0.005)
    hs = _u(rng, 0.06, 0.09) if variant != "coupe" else _u(rng, 0.08, 0.11)
    b.add("stem", cylinder(rs, hs + 0.002).translate((0, 0, tb - 0.001)))
    z0 = tb + hs
    Rb, Hb = {
        "tulip": (_u(rng, 0.035, 0.045), _u(rng, 0.08, 0.1)),
        "flute": (_u(rng, 0.022, 0.028), _u(rng, 0.11, 0.14)),
        "coupe": (_u(rng, 0.05, 0.06), _u(rng, 0.03, 0.045)),
    }[variant]
    t = 0.0025
    s = np.linspace(0, 1, 12)
    if variant == "tulip":
        r = Rb * np.sin(np.pi * (0.1 + 0.75 * s)) ** 0.8
    elif variant == "flute":
        r = Rb * np.clip(np.sin(np.pi * 0.5 * s) * 1.3, 0, 1) ** 0.6
    else:
        r = Rb * np.sqrt(s)
    r = np.maximum(r, rs * 1.2)
    outer = [(0, z0)] + list(zip(r, z0 + Hb * s)) + [(0, z0 + Hb)]
    b.add("bowl", revolve(outer, 40))
    inner = (
        [(0, z0 + 0.006)]
        + list(zip(np.maximum(r[1:] - t, 1e-3), z0 + 0.006 + (Hb - 0.006) * s[1:]))
        + [(max(r[-1] - t, 1e-3), z0 + Hb + 0.01), (0, z0 + Hb + 0.01)]
    )
    b.cut("bowl", revolve(inner, 40))
    mesh, lab = b.build(b.band("rim", 2, lo=z0 + Hb * 0.85, only=("bowl",)))
    return Generated(mesh, lab, variant, dict(height=z0 + Hb))


# ---------------------------------------------------------------- flat tools (length along x)


def _handle_bar(length: float, height: float, width: float, taper: float = 0.85) -> "object":
    """A rounded tool handle along −x from 0, slightly tapered towards its end."""
    prof = rounded_rect(length, height, min(height, width) * 0.45)
    prof[:, 1] *= np.interp(prof[:, 0], [-length / 2, length / 2], [taper, 1.0])
    return extrude(prof, width).translate((-length / 2, 0, 0))


@register("knife")
def knife(rng: np.random.Generator, variant: str) -> Generated:
    """A flat blade along +x and a handle bar along −x.  Blade height / length spans 0.07 (fillet) to 0.6
    (cleaver) (chef / paring / bread alone gave near-copies of the training knives)."""
    b = PartBuilder("knife")
    Lb, hb = {
        "chef": (_u(rng, 0.15, 0.22), _u(rng, 0.032, 0.055)),
        "paring": (_u(rng, 0.07, 0.11), _u(rng, 0.015, 0.024)),
        "bread": (_u(rng, 0.18, 0.24), _u(rng, 0.022, 0.034)),
        "cleaver": (_u(rng, 0.14, 0.20), _u(rng, 0.07, 0.10)),
        "fillet": (_u(rng, 0.15, 0.21), _u(rng, 0.012, 0.02)),
    }[variant]
    tb = _u(rng, 0.0015, 0.0025)
    x = np.linspace(0, 1, 14)
    if variant == "chef":  # spine straight, edge curving up to a tip at the spine
        edge = np.where(x < 0.6, 0.0, hb * ((x - 0.6) / 0.4) ** 2)
        spine = np.full_like(x, hb)
    elif variant == "paring":
        edge = hb * 0.5 * x**2
        spine = hb * (1 - 0.5 * x**2)
    elif variant == "cleaver":  # rectangular, the front corner rounded off at the spine
        edge = np.zeros_like(x)
        spine = np.where(x < 0.85, hb, hb * (1 - 0.4 * ((x - 0.85) / 0.15) ** 2))
    elif variant == "fillet":  # narrow, the tip swept up to the spine
        edge = hb * 0.7 * x**3
        spine = np.full_like(x, hb)
    else:  # bread: parallel, rounded tip
        edge = np.where(x < 0.9, 0.0, hb * 0.5 * ((x - 0.9) / 0.1) ** 2)
        spine = np.where(x < 0.9, hb, hb - hb * 0.5 * ((x - 0.9) / 0.1) ** 2)
    pts = np.vstack([np.stack([x * Lb, edge - hb / 2], 1), np.stack([x[::-1] * Lb, spine[::-1] - hb / 2], 1)])
    b.add("blade", extrude(pts, tb).translate((-0.003, 0, 0)))
    Lh = _u(rng, 0.08, 0.14) if variant != "paring" else _u(rng, 0.06, 0.10)
    hh = min(max(hb * 0.6, _u(rng, 0.015, 0.028)), 0.035)
    b.add("handle", _handle_bar(Lh, hh, _u(rng, 0.010, 0.022)).translate((0, (hb - hh) / 2 * 0.5, 0)))
    mesh, lab = b.build()
    return Generated(mesh, lab, variant, dict(blade=Lb, handle=Lh))


@register("scissors")
def scissors(rng: np.random.Generator, variant: str) -> Generated:
    b = PartBuilder("scissors")
    Lb = _u(rng, 0.07, 0.1) if variant != "kitchen" else _u(rng, 0.09, 0.12)
    wb = _u(rng, 0.010, 0.014)
    t = _u(rng, 0.0018, 0.0028)
    ang = _u(rng, 4.0, 9.0)
    blade = np.array([(0, -wb / 2), (Lb, -wb * 0.05), (Lb, wb * 0.05), (-0.012, wb / 2), (-0.012, -wb / 2)])
    b.add("blades", extrude(blade, t, center=False).rotate((0, 0, ang)))
    b.add("blades", extrude(blade * [1, -1], t, center=False).rotate((0, 0, -ang)).translate((0, 0, t * 0.8)))
    b.add("pivot", cylinder(wb * 0.35, 2.4 * t, segments=20).translate((0, 0, -0.3 * t)))
    ring_t = t * 1.8 + 0.001
    sizes = {
        "symmetric": ((0.014, 0.011), (0.014, 0.011)),
        "asymmetric": ((0.013, 0.011), (0.024, 0.011)),
        "kitchen": ((0.018, 0.013), (0.022, 0.013)),
    }[variant]
    for side, (a, c) in zip((1, -1), sizes):
        a, c = a * _u(rng, 0.9, 1.1), c * _u(rng, 0.9, 1.1)
        bar = _u(rng, 0.004, 0.006)
        cx, cy = -0.02 - a, side * (c + 0.003)
        ring = section(ellipse(a, c, 28, center=(cx, cy))) - section(ellipse(a - bar, c - bar, 28, center=(cx, cy)))
        arm = section(
            np.array(
                [
                    (-0.012, side * 0.001),
                    (-0.012, side * (wb / 2 + 0.001)),
                    (cx + a * 0.3, cy),
                    (cx + a * 0.9, cy - side * c * 0.6),
                ]
            )
        )
        b.add("handles", extrude(ring + arm, ring_t, center=False).translate((0, 0, -0.0005)))
    mesh, lab = b.build()
    return Generated(mesh, lab, variant, dict(blade=Lb))


@register("screwdriver")
def screwdriver(rng: np.random.Generator, variant: str) -> Generated:
    b = PartBuilder("screwdriver")
    Lh = _u(rng, 0.08, 0.11) if variant != "stubby" else _u(rng, 0.05, 0.065)
    Rh = _u(rng, 0.011, 0.016) if variant != "stubby" else _u(rng, 0.015, 0.019)
    z = np.linspace(0, 1, 10)
    r = Rh * (0.75 + 0.25 * np.sin(np.pi * (0.15 + 0.7 * z)))
    prof = [(0, 0)] + list(zip(r, z * Lh)) + [(Rh * 0.55, Lh + 0.006), (0, Lh + 0.006)]
    segments = 8 if rng.random() < 0.4 else 32  # fluted (octagonal) or round grip
    b.add("handle", revolve(prof, segments))
    Ls = _u(rng, 0.07, 0.15) if variant != "stubby" else _u(rng, 0.025, 0.04)
    rs = _u(rng, 0.0025, 0.0038)
    z0 = Lh + 0.004
    b.add("shaft", cylinder(rs, Ls + 0.002, segments=16).translate((0, 0, z0)))
    lt = _u(rng, 0.008, 0.012)
    zt = z0 + Ls
    if variant == "phillips":
        tip = cylinder(rs, lt, rs * 0.25, segments=16)
    else:
        tip = (cylinder(rs, 1e-3, segments=16) + box(rs * 2.2, rs * 0.5, 1e-3).translate((0, 0, lt))).hull()
    b.add("tip", tip.translate((0, 0, zt)))
    mesh, lab = b.build()
    return Generated(mesh, lab, variant, dict(handle=Lh, shaft=Ls))


@register("pan")
def pan(rng: np.random.Generator, variant: str) -> Generated:
    b = PartBuilder("pan")
    Rt = _u(rng, 0.10, 0.14) if variant != "paella" else _u(rng, 0.14, 0.18)
    H = {"frying": _u(rng, 0.035, 0.05), "saucepan": _u(rng, 0.07, 0.1), "paella": _u(rng, 0.04, 0.055)}[variant]
    Rb = Rt * (_u(rng, 0.75, 0.85) if variant != "saucepan" else _u(rng, 0.95, 1.0))
    t = _u(rng, 0.003, 0.005)
    b.add("body", revolve([(0, 0), (Rb, 0), (Rt, H), (Rt - t, H), (0, H)], 48))
    b.cut("body", revolve([(0, t), (Rb - t, t), (Rt - t, H), (Rt - t, H + 0.01), (0, H + 0.01)], 48))
    if variant == "paella":
        for side in (1, -1):
            a, c, bar = _u(rng, 0.025, 0.035), _u(rng, 0.03, 0.04), _u(rng, 0.006, 0.009)
            cx = Rt + a - bar - t  # the ring's inner edge overlaps the wall; the cavity cut trims the rest
            loop = section(ellipse(a, c, 24, center=(cx, 0))) - section(ellipse(a - bar, c - bar, 24, center=(cx, 0)))
            ring = extrude(loop, _u(rng, 0.005, 0.008)).translate((0, 0, H * 0.8))
            b.add("handle", ring if side == 1 else ring.rotate((0, 0, 180)))
    else:
        L = _u(rng, 0.16, 0.22)
        hgt, wid = _u(rng, 0.012, 0.02), _u(rng, 0.02, 0.03)
        bar = extrude(rounded_rect(L, wid, wid * 0.4), hgt).translate((L / 2, 0, 0))  # attach end at x = 0
        b.add("handle", bar.rotate((0, -_u(rng, 8.0, 18.0), 0)).translate((Rt - 0.012, 0, H * 0.8)))
    mesh, lab = b.build()
    return Generated(mesh, lab, variant, dict(radius=Rt, height=H))


@register("spatula")
def spatula(rng: np.random.Generator, variant: str) -> Generated:
    b = PartBuilder("spatula")
    Lh = _u(rng, 0.14, 0.2)
    lw, ww = _u(rng, 0.07, 0.1), _u(rng, 0.05, 0.08)
    t = _u(rng, 0.002, 0.0035)
    head = section(rounded_rect(lw, ww, ww * _u(rng, 0.1, 0.3)))
    if variant == "slotted":
        # slots as wide as a real turner's (6–10 mm at the nominal size; 3 mm ones vanished in the 50³ grid)
        n = int(rng.integers(3, 6))
        ws, ls = ww * _u(rng, 0.08, 0.12), lw * _u(rng, 0.45, 0.65)
        for k in range(n):
            y = -ww * 0.35 + ww * 0.7 * k / max(n - 1, 1)
            head = head - section(rounded_rect(ls, ws, ws * 0.45)).translate((lw * 0.05, y))
    head_solid = extrude(head, t).translate((lw / 2 + 0.015, 0, 0))
    neck = extrude(np.array([(0.0, -0.006), (0.02, -ww * 0.3), (0.02, ww * 0.3), (0.0, 0.006)]), t)
    if variant == "turner":
        tilt = _u(rng, 12.0, 25.0)
        head_solid = head_solid.rotate((0, tilt, 0))
        neck = neck.rotate((0, tilt, 0))
    b.add("head", head_solid)
    b.add("handle", neck)
    b.add("handle", _handle_bar(Lh, _u(rng, 0.016, 0.024), _u(rng, 0.008, 0.014)).translate((0.004, 0, 0)))
    mesh, lab = b.build()
    return Generated(mesh, lab, variant, dict(head=lw, handle=Lh))


@register("spoon")
def spoon(rng: np.random.Generator, variant: str) -> Generated:
    b = PartBuilder("spoon")
    a, c = {
        "tea": (_u(rng, 0.018, 0.022), _u(rng, 0.012, 0.015)),
        "table": (_u(rng, 0.028, 0.034), _u(rng, 0.018, 0.022)),
        "soup": (_u(rng, 0.025, 0.03), _u(rng, 0.023, 0.027)),
    }[variant]
    depth = c * _u(rng, 0.35, 0.5)
    t = 0.0015
    outer = ellipsoid(a, c, depth, 40)
    inner = ellipsoid(a - t, c - t, depth - t, 40).translate((0, 0, t))
    bowl = (outer - inner).trim_by_plane((0, 0, -1), 0.0)  # keep z ≤ 0: the lower half shell
    b.add("bowl", bowl.translate((a, 0, 0)))
    L = {"tea": _u(rng, 0.09, 0.11), "table": _u(rng, 0.12, 0.15), "soup": _u(rng, 0.12, 0.14)}[variant]
    hw = _u(rng, 0.008, 0.012)
    prof = np.array(
        [
            (0.004, -0.003),
            (0.004, 0.003),
            (-L * 0.4, hw * 0.35),
            (-L, hw * 0.5),
            (-L - hw * 0.3, 0),
            (-L, -hw * 0.5),
            (-L * 0.4, -hw * 0.35),
        ]
    )
    bar = extrude(prof, _u(rng, 0.002, 0.003)).rotate((0, _u(rng, -12.0, -6.0), 0))
    b.add("handle", bar.translate((0, 0, -0.0008)))
    mesh, lab = b.build()
    return Generated(mesh, lab, variant, dict(bowl=2 * a, handle=L))


@register("fork")
def fork(rng: np.random.Generator, variant: str) -> Generated:
    b = PartBuilder("fork")
    n = {"three_tine": 3, "four_tine": 4, "salad": 4}[variant]
    lt = _u(rng, 0.035, 0.05)
    w = _u(rng, 0.02, 0.026) if variant != "salad" else _u(rng, 0.026, 0.032)
    t = _u(rng, 0.0018, 0.0028)
    head = section(rounded_rect(lt, w, w * 0.15))
    gap = w * 0.09
    for k in range(1, n):
        y = -w / 2 + k * w / n
        head = head - section(rounded_rect(lt * 1.2, gap, gap * 0.45)).translate((lt * 0.28, y))
    b.add("tines", extrude(head, t).translate((lt / 2 + 0.01, 0, 0)))
    L = _u(rng, 0.11, 0.14)
    hw = _u(rng, 0.009, 0.013)
    prof = np.array(
        [
            (0.012, -w * 0.35),
            (0.012, w * 0.35),
            (-L * 0.4, hw * 0.3),
            (-L, hw * 0.5),
            (-L - hw * 0.3, 0),
            (-L, -hw * 0.5),
            (-L * 0.4, -hw * 0.3),
        ]
    )
    b.add("handle", extrude(prof, t * 1.1).rotate((0, _u(rng, -10.0, -4.0), 0)))
    mesh, lab = b.build()
    return Generated(mesh, lab, variant, dict(tines=lt, handle=L))


@register("hammer")
def hammer(rng: np.random.Generator, variant: str) -> Generated:
    b = PartBuilder("hammer")
    L = _u(rng, 0.24, 0.32)
    hr = _u(rng, 0.011, 0.016)
    handle = extrude(rounded_rect(hr * 2.4, hr * 1.6, hr * 0.7), L, center=False)  # along z
    b.add("handle", handle)
    if variant == "claw":
        lh, sh = _u(rng, 0.10, 0.13), _u(rng, 0.022, 0.028)
        face = cylinder(sh * 0.6, lh * 0.45, segments=24).rotate((0, 90, 0))
        claw_pts = [(0, sh / 2), (0, -sh / 2)]
        for s in np.linspace(0, 1, 8):
            claw_pts.append((-lh * 0.55 * s, -sh / 2 + sh * 0.9 * s**2))
        claw = extrude(np.array(claw_pts), sh * 0.9)
        claw = claw - box(lh * 0.5, sh * 0.5, sh * 0.18).translate((-lh * 0.45, sh * 0.2, 0))
        head = face + box(sh * 1.1, sh * 0.9, sh).translate((0, 0, 0)) + claw.rotate((90, 0, 0))
        b.add("head", head.translate((0, 0, L - sh * 0.3)))
    elif variant == "ball_peen":
        lh, rh = _u(rng, 0.09, 0.12), _u(rng, 0.012, 0.016)
        head = cylinder(rh, lh, segments=24, center=True).rotate((0, 90, 0))
        head = head + m3d_sphere(rh * 1.15).translate((-lh / 2, 0, 0))
        b.add("head", head.translate((0, 0, L - rh * 0.5)))
    else:
        lh, sh = _u(rng, 0.10, 0.14), _u(rng, 0.035, 0.05)
        b.add("head", extrude(rounded_rect(lh, sh, sh * 0.2), sh * 0.9).translate((0, 0, L - sh * 0.35)))
    mesh, lab = b.build()
    return Generated(mesh, lab, variant, dict(handle=L))


def m3d_sphere(r: float):
    return ellipsoid(r, r, r, 24)


@register("pen")
def pen(rng: np.random.Generator, variant: str) -> Generated:
    """Writing tools along +z, tip at z = 0.  The slenderness (length / diameter) spans 7 (highlighter) to 30
    (pencil) and the cross-section is round, hexagonal (pencil) or flattened (highlighter), so a test pen is
    not a resized copy of a training one."""
    b = PartBuilder("pen")
    if variant in ("pencil", "highlighter"):
        pencil = variant == "pencil"
        L = _u(rng, 0.15, 0.19) if pencil else _u(rng, 0.10, 0.13)
        a = _u(rng, 0.0032, 0.0042) if pencil else _u(rng, 0.008, 0.011)  # half-width
        c = a if pencil else a * _u(rng, 0.5, 0.75)  # half-depth
        lt = _u(rng, 0.015, 0.025) if pencil else _u(rng, 0.008, 0.014)
        xs = ellipse(a, c, 6) if pencil else rounded_rect(2 * a, 2 * c, c * 0.8)
        tip = [(0, 0), (a * 0.2, 0), (a, lt), (0, lt)]
        b.add(
            "tip",
            revolve(tip, 20)
            if pencil
            else extrude(np.array([(-a * 0.3, 0), (a * 0.3, 0), (a, lt), (-a, lt)]), 2 * c).rotate((90, 0, 0)),
        )
        lg = _u(rng, 0.03, 0.05)
        b.add("grip", extrude(xs, lg + 1e-4, center=False).translate((0, 0, lt - 1e-4)))
        b.add("barrel", extrude(xs, L - lt - lg, center=False).translate((0, 0, lt + lg - 1e-4)))
        if pencil:  # the eraser in its ferrule
            b.add("barrel", cylinder(a * 0.95, _u(rng, 0.008, 0.014), segments=16).translate((0, 0, L - 1e-3)))
        mesh, lab = b.build()
        return Generated(mesh, lab, variant, dict(length=L))
    L = _u(rng, 0.11, 0.16)
    R = _u(rng, 0.0035, 0.0065) if variant != "marker" else _u(rng, 0.0065, 0.0095)
    lt, lg = _u(rng, 0.008, 0.014), _u(rng, 0.025, 0.045)
    rg = _u(rng, 1.0, 1.3) if variant != "marker" else 1.0  # a rubber grip thicker than the barrel
    b.add("tip", revolve([(0, 0), (R * 0.15, 0), (R * 0.95, lt), (0, lt)], 20))
    grip = [(0, lt - 1e-4)]
    for z in np.linspace(lt, lt + lg, 8):
        grip.append((R * rg, z))
    grip.append((0, lt + lg))
    b.add("grip", revolve(grip, 20))
    b.add("barrel", cylinder(R, L - lt - lg, R * 0.95, segments=20).translate((0, 0, lt + lg - 1e-4)))
    if variant != "marker":  # pocket clip on the barrel end (a cap for the capped pen)
        cl = _u(rng, 0.03, 0.045)
        clip = box(0.0025, 0.0015, cl).translate((R + 0.0006, 0, L - cl / 2 - 0.004))
        b.add("barrel", clip + box(0.003, 0.002, 0.006).translate((R - 0.0005, 0, L - 0.006)))
    if variant == "click":
        b.add("barrel", cylinder(R * 0.45, 0.008, segments=16).translate((0, 0, L - 0.001)))
    if variant == "capped":
        b.add("barrel", cylinder(R * 1.12, 0.05, segments=20).translate((0, 0, L - 0.05)))
    mesh, lab = b.build()
    return Generated(mesh, lab, variant, dict(length=L))
