"""Random-forest point classifier (seed 002 §2.4), stored as plain arrays.

The forest is trained with scikit-learn and then saved as a compact ``.npz`` of
node arrays (feature, threshold, children, leaf class probabilities) that this
module evaluates with numpy.  That keeps the shipped model small (well under a
few MB), loadable without pickle and independent of the scikit-learn version.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pcrecon.errors import CorruptFile, InvalidParameter

CLASSES = ("scatter", "plane", "toeboard", "tube")
MODEL_PATH = Path(__file__).with_name("data") / "scaffold_forest.npz"


@dataclass(frozen=True, eq=False)
class Forest:
    """A random forest as flat arrays.

    ``feature`` (N,) int16 (-1 at leaves), ``threshold`` (N,) float32, ``left``/``right``
    (N,) int32 (absolute node indices), ``value`` (N, C) float16 class probabilities,
    ``roots`` (T,) int32 first node of each tree, ``feature_set`` name, ``n_features``.
    """

    feature: np.ndarray
    threshold: np.ndarray
    left: np.ndarray
    right: np.ndarray
    value: np.ndarray
    roots: np.ndarray
    feature_set: str
    n_features: int
    meta: dict

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        """Mean leaf probabilities over the trees, (m, C) float64."""
        X = np.asarray(X, np.float32)
        if X.ndim != 2 or X.shape[1] != self.n_features:
            raise InvalidParameter(
                f"the scaffold classifier expects {self.n_features} features "
                f"('{self.feature_set}'), got an array of shape {X.shape}")
        rows = np.arange(len(X))
        acc = np.zeros((len(X), self.value.shape[1]))
        for root in self.roots:
            node = np.full(len(X), root, np.int64)
            while True:
                f = self.feature[node]
                inner = f >= 0
                if not inner.any():
                    break
                ni = node[inner]
                go_left = X[rows[inner], f[inner]] <= self.threshold[ni]
                node[inner] = np.where(go_left, self.left[ni], self.right[ni])
            acc += self.value[node].astype(np.float64)
        return acc / len(self.roots)

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Most probable class index per row, (m,) int64."""
        return np.argmax(self.predict_proba(X), axis=1)

    def save(self, path: str | Path) -> Path:
        from pcrecon.io.atomic import atomic_path

        path = Path(path)
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez_compressed(
                    fh, feature=self.feature, threshold=self.threshold, left=self.left,
                    right=self.right, value=self.value, roots=self.roots,
                    feature_set=np.array(self.feature_set), n_features=np.array(self.n_features),
                    meta=np.array(repr(sorted(self.meta.items()))))
            os.chmod(tmp, 0o644)  # package data: readable by everyone (mkstemp makes 0600)
        return path


def from_sklearn(rf, feature_set: str, meta: dict | None = None) -> Forest:
    """Flatten a fitted ``sklearn.ensemble.RandomForestClassifier``."""
    feats, thr, left, right, val, roots = [], [], [], [], [], []
    base = 0
    for est in rf.estimators_:
        t = est.tree_
        roots.append(base)
        f = t.feature.astype(np.int16)
        leaf = t.children_left < 0
        f[leaf] = -1
        feats.append(f)
        thr.append(t.threshold.astype(np.float32))
        left.append(np.where(leaf, -1, t.children_left + base).astype(np.int32))
        right.append(np.where(leaf, -1, t.children_right + base).astype(np.int32))
        v = t.value[:, 0, :]
        v = v / np.clip(v.sum(axis=1, keepdims=True), 1e-12, None)
        val.append(v.astype(np.float16))
        base += t.node_count
    return Forest(np.concatenate(feats), np.concatenate(thr), np.concatenate(left),
                  np.concatenate(right), np.concatenate(val), np.array(roots, np.int32),
                  feature_set, int(rf.n_features_in_), dict(meta or {}))


def load(path: str | Path | None = None) -> Forest:
    """Load a forest saved by :meth:`Forest.save` (default: the shipped model)."""
    path = Path(path) if path is not None else MODEL_PATH
    if not path.is_file():
        raise CorruptFile(
            f"scaffold classifier model {path} not found; run 'pcrecon-ifc scaffold train' "
            "to create it")
    try:
        z = np.load(path, allow_pickle=False)
        return Forest(z["feature"], z["threshold"], z["left"], z["right"], z["value"],
                      z["roots"], str(z["feature_set"]), int(z["n_features"]),
                      {"description": str(z["meta"])})
    except (KeyError, ValueError, OSError) as exc:
        raise CorruptFile(f"{path}: not a pcrecon scaffold model ({exc})") from exc


def fit(X: np.ndarray, y: np.ndarray, feature_set: str, n_trees: int = 40,
        max_leaf_nodes: int = 600, seed: int = 0, meta: dict | None = None) -> Forest:
    """Train a class-balanced random forest (bagging, sqrt features per split).

    ``n_jobs=1`` and a fixed ``random_state`` make the result bit-for-bit
    reproducible; ``max_leaf_nodes`` bounds the model size.
    """
    from pcrecon.errors import require

    RandomForestClassifier = require("sklearn.ensemble", "pcrecon[train]").RandomForestClassifier
    if len(np.unique(y)) < 2:
        raise InvalidParameter("training needs points of at least two classes")
    rf = RandomForestClassifier(
        n_estimators=n_trees, max_leaf_nodes=max_leaf_nodes, min_samples_leaf=3,
        class_weight="balanced", random_state=seed, n_jobs=1)
    rf.fit(np.asarray(X, np.float32), np.asarray(y))
    # classes absent from the training labels still get a (zero) column
    forest = from_sklearn(rf, feature_set, meta)
    if len(rf.classes_) != len(CLASSES):
        full = np.zeros((len(forest.value), len(CLASSES)), np.float16)
        full[:, rf.classes_] = forest.value
        forest = Forest(forest.feature, forest.threshold, forest.left, forest.right, full,
                        forest.roots, feature_set, forest.n_features, forest.meta)
    return forest
