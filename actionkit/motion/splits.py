"""Train, validation and test splits of each dataset, and what each later experiment
can draw from them: defined once here, so every chapter uses the same clips.

- :class:`SplitPlan`: the split of every clip (by name) and, per class, the rule that
  made it and why. :func:`synthetic_plan` splits by subject, as Sun et al. split
  Human3.6M (:data:`~actionkit.motion.synthetic.SPLITS`); :func:`cmu_plan` keeps the
  first release's split of its 35 clips (a class by subject where it has at least
  :data:`MIN_SUBJECTS` subjects, else by clip, a class of one clip cut in time,
  :data:`TIME_FRACTIONS`, into pieces named ``"cmu/punch/02_05[0:278]"``) and sends each
  clip added later to the split its class's frames need most (:data:`TARGET_SHARES`);
  :func:`first_release_test` names the fixed test clips of the first release.
- :data:`EXPERIMENTS`: what one sample of each later experiment is, how many frames it
  needs and which splits it draws from. :func:`usage` says per class whether the
  experiment keeps it, how many clips, windows and frames each split gives, and why;
  :func:`summary` returns everything as plain dicts (for JSON), :func:`describe` as text.

Lengths, in frames at 30 fps: an experiment keeps a clip when it holds at least
``experiment.frames`` frames, with no padding; a clip of ``T`` frames then gives
``T - frames + 1`` *windows* (every start frame, stride 1). A class is kept when every
split the experiment draws from has a clip it keeps.

Taught in ``notebooks/02_motion_data.ipynb``; :meth:`MotionDataset.split_by
<actionkit.motion.dataset.MotionDataset.split_by>` turns a plan's split into a dataset.
"""

from __future__ import annotations

import dataclasses
import textwrap
from collections.abc import Sequence

from .clip import MotionClip
from .dataset import WindowConfig

SPLIT_NAMES = ("train", "validation", "test")
MIN_SUBJECTS = 3  # a class is split by subject when each split can have its own
TIME_FRACTIONS = (0.6, 0.2, 0.2)  # a class of one clip: its first 60 % train, 20 %, 20 %
ORDER = ("subjects or clips in name order: the last to test, the one before to validation, "
         "the rest to train (two: the second to test, none to validation)")  # fmt: skip
TARGET_SHARES = (0.6, 0.2, 0.2)  # train / validation / test frames a CMU clip added later aims at
ADDED_NOTE = ("; clips added after the first release go, in name order, to the split furthest "
              "below 60/20/20 % of its class's frames")  # fmt: skip
# the CMU clips of the kit's first release (35): their split never changes, so their test
# clips stay a fixed test set that numbers from before and after the additions share
FIRST_RELEASE = frozenset(f"cmu/{name}" for name in (
    "walk/02_01", "walk/02_02", "walk/07_01", "walk/07_06", "walk/08_01", "walk/08_03",
    "run/02_03", "run/09_01", "run/09_03", "run/09_05", "run/09_07", "run/09_09", "jump/02_04",
    "jump/01_01", "punch/02_05", "swordplay/02_07", "swordplay/02_08", "swordplay/02_09",
    "dance/05_02", "dance/05_03", "dance/05_05", "dance/05_08", "dance/05_11", "dance/05_14",
    "basketball/06_02", "basketball/06_03", "basketball/06_06", "basketball/06_08",
    "basketball/06_14", "basketball/06_15", "climb/01_02", "climb/01_04", "climb/01_14",
    "jump/16_01_cmunames", "jump/16_02_cmunames",
))  # fmt: skip


# --- the plans ---------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class ClassRule:
    """How one class is split: ``rule`` is ``"by subject"``, ``"by clip"`` or
    ``"by time"``; ``why`` says why, and which split is empty, if one is."""

    rule: str
    why: str


@dataclasses.dataclass(frozen=True)
class SplitPlan:
    """The split of every clip of one dataset.

    Attributes:
      dataset: its name (``"synthetic"``, ``"cmu"``).
      assignment: clip name -> ``"train"``, ``"validation"`` or ``"test"``. A clip cut
        in time is here as its pieces, ``f"{name}[{start}:{stop}]"``, not by its name.
      rules: action -> :class:`ClassRule`.
      cuts: clip name -> its pieces ``((split, start, stop), ...)``, contiguous and
        non-overlapping frame ranges.
      note: how the rules order subjects and clips, if they do.
    """

    dataset: str
    assignment: dict[str, str]
    rules: dict[str, ClassRule]
    cuts: dict[str, tuple[tuple[str, int, int], ...]] = dataclasses.field(default_factory=dict)
    note: str = ""

    def __post_init__(self):
        for name, split in self.assignment.items():
            if split not in SPLIT_NAMES:
                raise ValueError(f"assignment[{name!r}]: expected one of {SPLIT_NAMES}, "
                                 f"got {split!r}")  # fmt: skip

    def pieces(self, clips: Sequence[MotionClip]) -> list[MotionClip]:
        """Every clip of the plan, those cut in time as their pieces, in ``clips`` order."""
        out = []
        for clip in clips:
            if clip.name in self.cuts:
                out.extend(piece(clip, a, b) for _, a, b in self.cuts[clip.name])
            elif clip.name in self.assignment:
                out.append(clip)
            else:
                raise KeyError(f"clip {clip.name!r} is not in the {self.dataset} plan; "
                               "make the plan from these clips")  # fmt: skip
        return out

    def clips(self, clips: Sequence[MotionClip], split: str) -> list[MotionClip]:
        """The clips (and pieces) of ``clips`` that the plan puts in ``split``."""
        if split not in SPLIT_NAMES:
            raise ValueError(f"split: expected one of {SPLIT_NAMES}, got {split!r}")
        return [c for c in self.pieces(clips) if self.assignment[c.name] == split]

    def to_dict(self) -> dict:
        """The plan as plain dicts and lists (JSON)."""
        return {
            "dataset": self.dataset,
            "assignment": dict(self.assignment),
            "rules": {a: dataclasses.asdict(r) for a, r in self.rules.items()},
            "cuts": {n: [list(c) for c in cuts] for n, cuts in self.cuts.items()},
            "note": self.note,
        }


def piece(clip: MotionClip, start: int, stop: int) -> MotionClip:
    """Frames ``[start, stop)`` of ``clip`` as a clip named ``f"{clip.name}[{start}:{stop}]"``,
    with ``meta["piece_of"]`` and ``meta["frames"]`` saying where it comes from."""
    meta = {**clip.meta, "piece_of": clip.name, "frames": [int(start), int(stop)]}
    return dataclasses.replace(clip.slice(start, stop), name=f"{clip.name}[{start}:{stop}]",
                               meta=meta)  # fmt: skip


def _in_order(units: Sequence[str]) -> dict[str, str]:
    """Units (subjects or clip names) in name order: the last to test, the one before to
    validation, the rest to train; two units: train and test, no validation."""
    units = sorted(units)
    if len(units) == 1:
        return {units[0]: "train"}
    if len(units) == 2:
        return {units[0]: "train", units[1]: "test"}
    return {**dict.fromkeys(units[:-2], "train"), units[-2]: "validation", units[-1]: "test"}


def _by_class(clips: Sequence[MotionClip]) -> dict[str, list[MotionClip]]:
    groups: dict[str, list[MotionClip]] = {}
    for clip in clips:
        groups.setdefault(clip.action, []).append(clip)
    names = [c.name for c in clips]
    if len(set(names)) != len(names):
        raise ValueError("clips: expected unique names, got duplicates")
    return dict(sorted(groups.items()))


def _listing(members: dict[str, str]) -> str:
    """``"cmu02 | cmu07 | cmu08"``: the members of train | validation | test."""
    return " | ".join(", ".join(m for m in members if members[m] == s) or "none"
                      for s in SPLIT_NAMES)  # fmt: skip


def _empty_note(plan_splits: Sequence[str]) -> str:
    empty = [s for s in SPLIT_NAMES if s not in plan_splits]
    return f"; no {' or '.join(empty)} clips" if empty else ""


def synthetic_plan(clips: Sequence[MotionClip]) -> SplitPlan:
    """The synthetic clips split by subject: :data:`~actionkit.motion.synthetic.SPLITS`
    (Human3.6M's S1, S6, S7, S8 to train, S5 to validate, S9, S11 to test, as Sun et al.)."""
    from .synthetic.subjects import SPLITS, split_of

    assignment, rules = {}, {}
    for action, members in _by_class(clips).items():
        for clip in members:
            assignment[clip.name] = split_of(clip.subject)
        why = "Human3.6M's subjects, as Sun et al.: " + " | ".join(
            ", ".join(SPLITS[s]) for s in SPLIT_NAMES
        )
        rules[action] = ClassRule("by subject", why + _empty_note(
            [assignment[c.name] for c in members]))  # fmt: skip
    return SplitPlan("synthetic", assignment, rules)


def _release_plan(clips: Sequence[MotionClip]) -> SplitPlan:
    """The first release's clips split per class, deterministically (names in sorted order):

    - **by subject** where a class has at least :data:`MIN_SUBJECTS` subjects, so that each
      split has its own (the last subject to test, the one before to validation);
    - **by clip** where it has fewer but several clips (the last clip to test, the one
      before to validation): its splits share a subject;
    - **by time** where it has one clip: cut into contiguous, non-overlapping pieces
      (:data:`TIME_FRACTIONS` of its frames) rather than kept whole in one split, so that
      the class can be validated and tested too; the pieces share subject and session.

    On the packaged clips: jump and walk by subject (three subjects each); basketball,
    climb, dance and swordplay (one subject each) and run (two) by clip; punch (one clip,
    463 frames) by time.

    A subject may be in one split for one class and in another for the next (CMU
    subject 2 walks in training and jumps in validation): only a class split by subject
    is tested on people it never saw.
    """
    assignment, rules, cuts = {}, {}, {}
    for action, members in _by_class(clips).items():
        subjects = sorted({c.subject for c in members})
        if len(subjects) >= MIN_SUBJECTS:
            split = _in_order(subjects)
            for clip in members:
                assignment[clip.name] = split[clip.subject]
            why = f"{len(subjects)} subjects, in name order: {_listing(split)}"
            rule = "by subject"
        elif len(members) >= 2:
            split = _in_order([c.name for c in members])
            assignment.update(split)
            who = (f"one subject ({subjects[0]})" if len(subjects) == 1
                   else f"{len(subjects)} subjects ({', '.join(subjects)}), fewer than "
                        f"{MIN_SUBJECTS}")  # fmt: skip
            why = f"{who}: {len(members)} clips, in name order"
            rule = "by clip"
        else:
            (clip,) = members
            t = clip.num_frames
            stops = [round(t * sum(TIME_FRACTIONS[: i + 1])) for i in range(3)]
            bounds = list(zip([0] + stops[:-1], stops))
            cuts[clip.name] = tuple((s, a, b) for s, (a, b) in zip(SPLIT_NAMES, bounds) if b > a)
            for s, a, b in cuts[clip.name]:
                assignment[f"{clip.name}[{a}:{b}]"] = s
            percent = "/".join(f"{round(100 * f)}" for f in TIME_FRACTIONS)
            why = (f"one clip, {t} frames, cut {percent} %: "
                   + " | ".join(f"[{a}:{b}]" for _, a, b in cuts[clip.name]))  # fmt: skip
            rule = "by time"
        used = [assignment[c.name] for c in members if c.name not in cuts]
        used += [s for c in members for s, _, _ in cuts.get(c.name, ())]
        rules[action] = ClassRule(rule, why + _empty_note(used))
    return SplitPlan("cmu", assignment, rules, cuts, note=ORDER)


def cmu_plan(clips: Sequence[MotionClip], *, fixed=FIRST_RELEASE) -> SplitPlan:
    """The CMU clips split per class, deterministically.

    The clips named in ``fixed`` (default the first release, :data:`FIRST_RELEASE`, 35
    clips) keep the split they always had (:func:`_release_plan`: by subject, by clip or
    by time, as that function says), so the test clips every earlier number was measured
    on stay the test clips. Each clip added later joins, per class in name order, the
    split whose share of the class's frames is furthest below :data:`TARGET_SHARES`
    (60 / 20 / 20 % of all the class's frames, the added clips included; ties go to
    training). A class with no fixed clip is split by :func:`_release_plan` alone. On the
    packaged clips the 25 added ones go mostly to training, where the data was thinnest:
    :func:`describe` lists where each went.

    A class split by subject keeps that property only if its added clips are all of
    its training subjects: the added walks are of subjects 7 and 8 (validation and
    test walkers in the first release), so walk is now tested on a subject it also
    trains on, like every class with one subject.
    """
    fixed = frozenset(fixed)
    anchored = {c.action for c in clips if c.name in fixed}
    first = [c for c in clips if c.name in fixed or c.action not in anchored]
    added = [c for c in clips if c.name not in fixed and c.action in anchored]
    base = _release_plan(first) if first else SplitPlan("cmu", {}, {}, note=ORDER)
    assignment, rules = dict(base.assignment), dict(base.rules)
    pieces = base.pieces(first)
    for action, members in _by_class(added).items():
        total = sum(c.num_frames for c in pieces if c.action == action)
        total += sum(c.num_frames for c in members)
        have = {s: sum(c.num_frames for c in pieces
                       if c.action == action and assignment[c.name] == s)
                for s in SPLIT_NAMES}  # fmt: skip
        placed = {s: [] for s in SPLIT_NAMES}
        for clip in sorted(members, key=lambda c: c.name):
            deficit = {s: share * total - have[s] for s, share in zip(SPLIT_NAMES, TARGET_SHARES)}
            split = max(SPLIT_NAMES, key=lambda s: (deficit[s], -SPLIT_NAMES.index(s)))
            assignment[clip.name] = split
            have[split] += clip.num_frames
            placed[split].append(clip.name.rsplit("/", 1)[-1])
        where = " | ".join(", ".join(placed[s]) or "none" for s in SPLIT_NAMES)
        share = " / ".join(f"{round(100 * have[s] / total)}" for s in SPLIT_NAMES)
        why = (f"{len(members)} added clip{'s' * (len(members) != 1)} by frames toward "
               f"{'/'.join(str(round(100 * f)) for f in TARGET_SHARES)} %: {where} "
               f"(now {share} % of {total} frames)")  # fmt: skip
        old = rules.get(action)
        rules[action] = ClassRule(old.rule + " + added" if old else "added",
                                  f"{old.why}; {why}" if old else why)  # fmt: skip
    return SplitPlan("cmu", assignment, rules, base.cuts, note=ORDER + ADDED_NOTE)


def first_release_test(plan: SplitPlan, *, fixed=FIRST_RELEASE) -> list[str]:
    """The names (pieces included) of the test clips of the first release (``fixed``): the
    CMU test set every number before the clips were added was measured on."""
    return [n for n, s in plan.assignment.items()
            if s == "test" and n.split("[", 1)[0] in fixed]  # fmt: skip


# --- the experiments ------------------------------------------------------------------------

DELTA_T = 8  # frames per memory item (Sun et al.)
K = 3  # items per long-term item; consecutive items share a frame
ACTOR_FRAMES = 60  # ACTOR's training length
ACTOR_DURATIONS = (40, 60, 80, 100)  # the lengths its experiments generate


@dataclasses.dataclass(frozen=True)
class Experiment:
    """What one later experiment draws from a plan.

    Attributes:
      name: its key in :data:`EXPERIMENTS`.
      frames: frames one sample needs; shorter clips are not used (no padding).
      splits: the splits it draws from.
      noun: what one sample is called (``"window"``).
      sample: one line on what a sample is and where the numbers come from.
      durations: other lengths the experiment runs at, if any (:func:`describe`
        says what each drops).
    """

    name: str
    frames: int
    splits: tuple[str, ...]
    noun: str
    sample: str
    durations: tuple[int, ...] = ()


EXPERIMENTS: dict[str, Experiment] = {
    e.name: e
    for e in (
        Experiment("memory_bank", K * (DELTA_T - 1) + 1, ("train",), "long-term item",
                   f"long-term items: K = {K} items of Δt = {DELTA_T} frames, each starting on "
                   f"the last frame of the one before, K(Δt - 1) + 1 = {K * (DELTA_T - 1) + 1} "
                   "frames; the bank holds training clips only"),
        Experiment("predictor", WindowConfig().length, SPLIT_NAMES, "window",
                   f"windows of {WindowConfig().observed} observed + {WindowConfig().future} "
                   "future frames (Sun et al.)"),
        Experiment("actor", ACTOR_FRAMES, ("train", "test"), "crop",
                   f"crops of {ACTOR_FRAMES} consecutive frames (ACTOR's default; its "
                   f"durations are {', '.join(map(str, ACTOR_DURATIONS))}), never padded; "
                   "test clips are its 'Real' row", durations=ACTOR_DURATIONS),
        Experiment("estimation", 1, SPLIT_NAMES, "frame",
                   "frames: the 2D-to-3D stage estimates each frame on its own"),
    )
}  # fmt: skip


def _experiment(experiment) -> Experiment:
    if isinstance(experiment, Experiment):
        return experiment
    if experiment not in EXPERIMENTS:
        raise ValueError(f"experiment: expected one of {sorted(EXPERIMENTS)}, got {experiment!r}")
    return EXPERIMENTS[experiment]


def _span(lengths) -> str:
    lo, hi = min(lengths), max(lengths)
    return f"{lo}" if lo == hi else f"{lo}–{hi}"


def usage(plan: SplitPlan, clips: Sequence[MotionClip], experiment, *,
          frames: int | None = None) -> dict[str, dict]:  # fmt: skip
    """Per class, what ``experiment`` (a name or an :class:`Experiment`) can draw.

    ``frames`` overrides the experiment's sample length (e.g. ACTOR at 100 frames).
    Returns ``{action: {"kept": bool, "clips": {split: n}, "windows": {split: n},
    "frames": {split: n}, "why": str}}`` over the experiment's splits, counting only the
    clips it keeps (at least ``frames`` long); windows are start frames, stride 1.
    """
    exp = _experiment(experiment)
    need = exp.frames if frames is None else int(frames)
    pieces = plan.pieces(clips)
    out = {}
    for action in sorted(plan.rules):
        mine = {s: [c.num_frames for c in pieces if c.action == action
                    and plan.assignment[c.name] == s] for s in exp.splits}  # fmt: skip
        usable = {s: [t for t in ts if t >= need] for s, ts in mine.items()}
        kept = all(usable.values())
        every = [t for ts in mine.values() for t in ts]
        n, u = len(every), sum(len(v) for v in usable.values())
        if kept and need == 1:
            why = "kept: per frame, every clip serves"
        elif kept and u == n:
            which = "its clip" if n == 1 else "both clips" if n == 2 else f"all {n} clips"
            which += f" ({_span(every)}"
            why = f"kept: {which} frames) hold{'s' * (n == 1)} a {need}-frame {exp.noun}"
        elif kept:
            short = sorted(t for t in every if t < need)
            why = (f"kept: {u} of {n} clips hold a {need}-frame {exp.noun}; "
                   f"{n - u} {'is' if n - u == 1 else 'are'} {_span(short)} frames")  # fmt: skip
        elif not every:
            why = f"dropped: the plan gives it no {' or '.join(exp.splits)} clips"
        elif u == 0:
            where = "" if len(exp.splits) == len(SPLIT_NAMES) else " and ".join(exp.splits) + " "
            why = f"dropped: its {where}clips are {_span(every)} frames, a {exp.noun} needs {need}"
        else:
            lacking = [s for s in exp.splits if not usable[s]]
            why = "dropped: " + "; ".join(
                f"its {s} clips are {_span(mine[s])} frames, a {exp.noun} needs {need}"
                if mine[s] else f"no {s} clips" for s in lacking)  # fmt: skip
        out[action] = {
            "kept": kept,
            "clips": {s: len(v) for s, v in usable.items()},
            "windows": {s: sum(t - need + 1 for t in v) for s, v in usable.items()},
            "frames": {s: sum(v) for s, v in usable.items()},
            "why": why,
        }
    return out


def shared_subjects(plan: SplitPlan, clips: Sequence[MotionClip]) -> dict[str, list[str]]:
    """Subjects the plan puts in more than one split (through different classes)."""
    where: dict[str, set[str]] = {}
    for c in plan.pieces(clips):
        where.setdefault(c.subject, set()).add(plan.assignment[c.name])
    return {s: [x for x in SPLIT_NAMES if x in v] for s, v in sorted(where.items()) if len(v) > 1}


def summary(plan: SplitPlan, clips: Sequence[MotionClip], experiments=None) -> dict:
    """The plan and every experiment's :func:`usage` of it, as plain dicts (JSON).

    ``experiments``: names or :class:`Experiment` s; default all of :data:`EXPERIMENTS`.
    """
    experiments = [_experiment(e) for e in (experiments or EXPERIMENTS)]
    pieces = plan.pieces(clips)
    classes = {}
    for action, rule in sorted(plan.rules.items()):
        split = {s: [c for c in pieces if c.action == action and plan.assignment[c.name] == s]
                 for s in SPLIT_NAMES}  # fmt: skip
        classes[action] = {
            "rule": rule.rule,
            "why": rule.why,
            "clips": {s: [c.name for c in v] for s, v in split.items()},
            "frames": {s: sum(c.num_frames for c in v) for s, v in split.items()},
        }
    return {
        "dataset": plan.dataset,
        "note": plan.note,
        "classes": classes,
        "shared_subjects": shared_subjects(plan, clips),
        "experiments": {
            e.name: {
                "frames": e.frames,
                "splits": list(e.splits),
                "sample": e.sample,
                "classes": usage(plan, clips, e),
                "dropped_at": {
                    d: {
                        a: u["why"]
                        for a, u in usage(plan, clips, e, frames=d).items()
                        if not u["kept"]
                    }
                    for d in e.durations
                },
            }  # fmt: skip
            for e in experiments
        },
    }


def _table(
    title: str,
    columns: Sequence[str],
    rows: list[tuple[str, list[str], str]],
    notes: Sequence[str] = (),
) -> list[str]:
    """Lines of a text table: ``rows`` are ``(class, cells, why)``; classes whose cells
    and why are equal share a row (``"all 12 classes"`` when every class does)."""
    groups: dict[tuple, list[str]] = {}
    for action, cells, why in rows:
        groups.setdefault((*cells, why), []).append(action)
    if len(groups) == 1 and len(rows) > 1:
        groups = {key: [f"all {len(rows)} classes"] for key in groups}
    table = [["class", *columns, "why"]] + [[", ".join(v), *k] for k, v in groups.items()]
    widths = [max(len(r[i]) for r in table) for i in range(len(columns) + 1)]
    lines = textwrap.wrap(title, 100, subsequent_indent="  ")
    for r in table:
        cells = [f"{r[0]:<{widths[0]}}"] + [f"{c:>{w}}" for c, w in zip(r[1:-1], widths[1:])]
        lines.append("  " + "  ".join(cells) + "   " + r[-1])
    for note in notes:
        lines += textwrap.wrap(note, 100, initial_indent="  ", subsequent_indent="    ")
    return lines


def describe(plan: SplitPlan, clips: Sequence[MotionClip], experiments=None) -> str:
    """:func:`summary` as text: the plan per class (clips / frames per split), then per
    experiment what it keeps or drops and why (clips / windows per split)."""
    info = summary(plan, clips, experiments)
    cell = lambda n, m: f"{n} / {m}" if n else "-"  # noqa: E731
    n_out = sum(len(v) for c in info["classes"].values() for v in c["clips"].values())
    cut = f", {n_out} after cutting in time" if n_out != len(clips) else ""
    by_splits: dict[str, list[str]] = {}
    for subject, where in info["shared_subjects"].items():
        by_splits.setdefault("/".join(where), []).append(subject)
    shared = "; ".join(f"in {k}: {', '.join(v)}" for k, v in by_splits.items())
    notes = [plan.note] if plan.note else []
    if shared:
        notes.append(f"subjects in several splits (by clip, by time or through other classes): "
                     f"{shared}")  # fmt: skip
    lines = _table(
        f"{plan.dataset}: {len(clips)} clips{cut}; clips / frames per split",
        ["rule", *SPLIT_NAMES],
        [(a, [c["rule"], *(cell(len(c["clips"][s]), c["frames"][s]) for s in SPLIT_NAMES)],
          c["why"]) for a, c in info["classes"].items()],
        notes,
    )  # fmt: skip
    for name, e in info["experiments"].items():
        dropped = [a for a, u in e["classes"].items() if not u["kept"]]
        kept = len(e["classes"]) - len(dropped)
        title = (f"{name}: {e['sample']}. Keeps {kept} of {len(e['classes'])} classes"
                 + (f", drops {', '.join(dropped)}" if dropped else "")
                 + "; clips / windows per split")  # fmt: skip
        rows = [(a, [cell(u["clips"][s], u["windows"][s]) for s in e["splits"]], u["why"])
                for a, u in e["classes"].items()]  # fmt: skip
        notes = [f"at {d} frames: " + ("; ".join(f"{a} {why}" for a, why in gone.items())
                                       or "keeps every class")
                 for d, gone in e["dropped_at"].items() if d != e["frames"]]  # fmt: skip
        lines += ["", *_table(title, e["splits"], rows, notes)]
    return "\n".join(lines)
