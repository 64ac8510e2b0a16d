"""The Python module against the executables: the same features as `build-model features`,
the same decisions as `runtime`, ValueError for bad frames. Run by ctest (python_test) with
PYTHONPATH=build/python and WMSCENE_BIN=build/bin; a fixture that cannot be made fails every
test, it never skips."""
import json
import os
import shutil
import subprocess
import unittest

import numpy as np

import wmscene

BIN = os.environ.get("WMSCENE_BIN", "")
WORK = os.path.join(os.environ.get("WMSCENE_BINARY_DIR", "."), "test-data", "python")


def run(*args):
    """Runs an executable of bin/; CalledProcessError (with its stderr) when it fails."""
    return subprocess.run([os.path.join(BIN, args[0]), *args[1:]], check=True, capture_output=True, text=True)


def write_ppm(path, bgr):
    """A BGR uint8 frame as a binary PPM (RGB on disk), a format io::load_image reads."""
    h, w, _ = bgr.shape
    with open(path, "wb") as f:
        f.write(b"P6\n%d %d\n255\n" % (w, h))
        f.write(np.ascontiguousarray(bgr[:, :, ::-1]).tobytes())


def read_labels(csv_path, column):
    """file -> 0/1 of a label CSV (files relative to its folder, as the runtime reads them)."""
    rows = {}
    with open(csv_path) as f:
        header = f.readline().strip().split(",")
        col = header.index(column)
        for line in f:
            cells = line.strip().split(",")
            if len(cells) > col:
                rows[os.path.join(os.path.dirname(csv_path), cells[0])] = cells[col] == "1"
    return rows


def decisions(row):
    """What must agree between the executable's row and the module's dict."""
    keep = ("frame", "decision", "votes", "wm", "label", "correct", "perceptron", "svm", "distance_computations")
    d = {k: row.get(k) for k in keep}
    d["chunks"] = [(c["percept"], c["area"], c["bbox"]) for c in row["chunks"]]
    return d


class ModuleTest(unittest.TestCase):
    setup_error = None

    @classmethod
    def setUpClass(cls):
        try:
            for exe in ("make-hallway", "build-model", "runtime", "evaluate", "make-conditions"):
                if not os.path.exists(os.path.join(BIN, exe)):
                    raise RuntimeError("%s not found in WMSCENE_BIN='%s'" % (exe, BIN))
            shutil.rmtree(WORK, ignore_errors=True)
            os.makedirs(WORK)
            run("make-hallway", "--preset", "percepts", "--out", WORK + "/h", "--seed", "1", "--size", "240x160",
                "--log-level", "quiet")
            run("make-hallway", "--preset", "exp2", "--out", WORK + "/exp2", "--seed", "1", "--size", "240x160",
                "--log-level", "quiet")
            # Percepts from seven training frames (every third), the classifiers from 24 exp2
            # frames (a WM of size 1 in the reliable mode, which tells the places apart here), the
            # runtime on 12 others (half of them targets): a build of a few seconds.
            train = sorted(read_labels(WORK + "/h/train/labels.csv", "target"))
            with open(WORK + "/train.csv", "w") as f:
                f.write("file\n" + "".join(os.path.abspath(p) + "\n" for p in train[::3]))
            exp2 = read_labels(WORK + "/exp2/labels.csv", "target")
            names = sorted(exp2)
            for csv, chosen in (("wm.csv", names[0::3][:24]), ("test.csv", names[1::3][:12])):
                with open(os.path.join(WORK, csv), "w") as f:
                    f.write("file,target\n" + "".join("%s,%d\n" % (os.path.abspath(p), exp2[p]) for p in chosen))
            run("build-model", "--images", WORK + "/train.csv", "--out", WORK + "/model.h5", "--device", "scalar",
                "--labels", WORK + "/wm.csv", "--target", "target", "--wm-size", "1", "--wm-mode", "reliable", "--seed", "1",
                "--log-level", "quiet")
            cls.test_labels = {os.path.abspath(p): exp2[p] for p in names[1::3][:12]}
            cls.test_frames = sorted(cls.test_labels)
        except (OSError, RuntimeError, subprocess.CalledProcessError) as e:
            cls.setup_error = "%s %s" % (e, getattr(e, "stderr", "") or "")

    def setUp(self):
        if self.setup_error:
            self.fail("setup failed: " + self.setup_error)

    def assert_features_equal(self, a, b):
        (ip_a, ix_a, v_a), t_a = a
        (ip_b, ix_b, v_b), t_b = b
        np.testing.assert_array_equal(ip_a, ip_b)
        np.testing.assert_array_equal(ix_a, ix_b)
        np.testing.assert_array_equal(v_a, v_b)
        np.testing.assert_array_equal(t_a, t_b)

    # ---- features --------------------------------------------------------------------------

    def test_features_equal_build_model_features_on_a_hallway_frame(self):
        image = sorted(os.path.join(WORK, "h", "test", n) for n in os.listdir(WORK + "/h/test") if n.endswith(".jpg"))[0]
        run("build-model", "features", "--image", image, "--out", WORK + "/f0.h5", "--device", "scalar")
        from_file = wmscene.read_features(WORK + "/f0.h5")
        here = wmscene.extract_features(wmscene.load_image(image), device="scalar")
        self.assert_features_equal(here, from_file)
        (indptr, indices, values), texture = here
        self.assertEqual(len(indptr) - 1, 23 * 15)  # 240x160, N=15, M=10
        self.assertEqual(texture.shape, (23 * 15, 40))
        self.assertEqual(indices.dtype, np.int32)
        self.assertEqual(values.dtype, np.float32)

    def test_features_of_an_array_equal_those_of_the_same_frame_on_disk(self):
        # Channel order and layout: a numpy frame (BGR), a non-contiguous view of it, and the
        # same pixels written as PPM and read by the executable.
        rng = np.random.default_rng(5)
        frame = rng.integers(0, 256, size=(40, 50, 3), dtype=np.uint8)
        write_ppm(WORK + "/random.ppm", frame)
        run("build-model", "features", "--image", WORK + "/random.ppm", "--out", WORK + "/random.h5", "--device",
            "scalar", "--window", "18", "--shift", "12", "--bins", "10x5x5")
        from_file = wmscene.read_features(WORK + "/random.h5")
        here = wmscene.extract_features(frame, window=18, shift=12, bins="10x5x5", device="scalar")
        self.assert_features_equal(here, from_file)
        wide = np.zeros((40, 100, 3), dtype=np.uint8)
        wide[:, ::2] = frame
        view = wide[:, ::2]
        self.assertFalse(view.flags["C_CONTIGUOUS"])
        self.assert_features_equal(wmscene.extract_features(view, window=18, shift=12, bins="10x5x5", device="scalar"),
                                   from_file)

    def test_a_pure_red_frame_falls_in_the_bin_of_the_definition(self):
        # DESIGN.md: R=1, G=B=0 -> h=0, S=1, V=1 -> bins (0, 9, 9) -> index 0*100 + 9*10 + 9 = 99.
        frame = np.zeros((30, 30, 3), dtype=np.uint8)
        frame[:, :, 2] = 255
        (indptr, indices, values), texture = wmscene.extract_features(frame, device="scalar")
        self.assertEqual(len(indptr) - 1, 4)  # windows at 0 and 10 in each direction
        np.testing.assert_array_equal(indptr, [0, 1, 2, 3, 4])
        np.testing.assert_array_equal(indices, [99, 99, 99, 99])
        np.testing.assert_array_equal(values, [1.0, 1.0, 1.0, 1.0])
        np.testing.assert_array_equal(texture.sum(axis=1) <= 1.0 + 1e-5, [True] * 4)

    def test_the_gradient_block_follows_the_gabor_values(self):
        # A vertical step edge: intensity changes along x, so the gradient's orientation is 0,
        # shared half and half between the first and the last of the 8 bins (docs/features.md).
        frame = np.full((15, 15, 3), 50, dtype=np.uint8)
        frame[:, 7:, :] = 200
        _, plain = wmscene.extract_features(frame, device="scalar")
        _, texture = wmscene.extract_features(frame, gradient="hog", gradient_cells=1, device="scalar")
        self.assertEqual(texture.shape, (1, plain.shape[1] + 8))
        np.testing.assert_array_equal(texture[:, :plain.shape[1]], plain)
        np.testing.assert_allclose(texture[0, plain.shape[1]:], [0.5, 0, 0, 0, 0, 0, 0, 0.5], atol=1e-6)
        with self.assertRaisesRegex(ValueError, "gradient_bins"):
            wmscene.extract_features(frame, gradient="hog", gradient_bins=1)

    def test_local_colour_norm_gives_a_dimmed_surface_the_histogram_of_the_lit_one(self):
        # One flat surface, lit on the right and at half the light on the left (docs/features.md,
        # "local"): the radius is round(0.25 * 15) = 4, so the boxes of the first window (x 0-14)
        # and of the last (x 40-54) each lie within one half, where every pixel is its own mean.
        frame = np.zeros((15, 60, 3), dtype=np.uint8)
        frame[:, :30] = (20, 40, 80)
        frame[:, 30:] = (40, 80, 160)
        def first_and_last(**kw):
            (indptr, indices, values), _ = wmscene.extract_features(frame, device="scalar", **kw)
            return [indices[indptr[w]:indptr[w + 1]].tolist() for w in (0, len(indptr) - 2)]
        plain, local = first_and_last(), first_and_last(colour_norm="local")
        self.assertNotEqual(plain[0], plain[1])
        self.assertEqual(local[0], local[1])
        with self.assertRaisesRegex(ValueError, "colour_norm"):
            wmscene.extract_features(frame, colour_norm="retinex")

    # ---- the runtime -----------------------------------------------------------------------

    def runtime_rows(self, *extra):
        out = WORK + "/rt%d.jsonl" % len(extra)
        run("runtime", "--model", WORK + "/model.h5", "--input", WORK + "/test.csv", "--output", out, "--device", "scalar",
            "--log-level", "quiet", *extra)
        with open(out) as f:
            rows = [json.loads(line) for line in f]
        self.assertTrue(rows[-1]["summary"])
        return rows[:-1]

    def test_runtime_process_gives_the_decisions_of_the_runtime_executable(self):
        expected = self.runtime_rows("--labels", WORK + "/test.csv", "--target", "target")
        rt = wmscene.Runtime(wmscene.load_model(WORK + "/model.h5"), device="scalar")
        got = [rt.process(wmscene.load_image(p), source=p, label=self.test_labels[p]) for p in self.test_frames]
        self.assertEqual(len(got), len(expected))
        self.assertEqual(len(expected), 12)
        # Both labels and both decisions occur, so that agreeing is not agreeing on a constant.
        self.assertEqual(sorted({r["label"] for r in expected}), ["non-target", "target"])
        self.assertEqual(sorted({r["decision"] for r in expected}), ["non-target", "target"])
        self.assertEqual(set(got[0].keys()), set(expected[0].keys()))
        for g, e in zip(got, expected):
            self.assertEqual(g["source"], e["source"])
            self.assertEqual(decisions(g), decisions(e))
        self.assertEqual(rt.overlay(wmscene.load_image(self.test_frames[-1])).shape, (160, 240, 3))

    def test_learning_through_feedback_gives_the_decisions_of_runtime_learn(self):
        expected = self.runtime_rows("--labels", WORK + "/test.csv", "--target", "target", "--learn",
                                     "--epsilon", "0")
        rt = wmscene.Runtime(wmscene.load_model(WORK + "/model.h5"), device="scalar", learn=True, epsilon=0)
        got = []
        for p in self.test_frames:
            row = rt.process(wmscene.load_image(p), source=p)
            rt.feedback(self.test_labels[p])
            got.append(row)
        for g, e in zip(got, expected):
            e = decisions(e)
            e["label"] = e["correct"] = None  # the module's rows had no label (given afterwards)
            self.assertEqual(decisions(g), e)

    def test_model_exposes_its_percepts_and_parameters(self):
        m = wmscene.load_model(WORK + "/model.h5")
        self.assertGreater(len(m.percepts), 1)
        self.assertEqual([p["id"] for p in m.percepts], list(range(1, len(m.percepts) + 1)))
        self.assertEqual(m.params["window"], 15)
        self.assertEqual(m.params["bins"], "100x10x10")
        self.assertEqual(m.classifiers["wm_size"], 1)
        self.assertEqual(m.classifiers["target_column"], "target")
        self.assertEqual(len(m.training_files), 7)

    def test_keypoints_give_positions_and_the_descriptor_bits_of_the_keypoint_rows(self):
        def rows(f):
            (indptr, indices, values), texture = wmscene.extract_features(f, units="orb", keypoints=200)
            return indptr, indices
        frames = [wmscene.load_image(p) for p in self.test_frames]
        frame = max(frames, key=lambda f: len(rows(f)[0]))  # the small frames' richest
        indptr, indices = rows(frame)
        points, desc = wmscene.keypoints(frame, keypoints=200)
        n = len(indptr) - 1
        self.assertGreater(n, 10)
        self.assertEqual(points.shape, (n, 2))
        self.assertEqual(desc.shape, (n, 32))
        self.assertEqual(desc.dtype, np.uint8)
        self.assertTrue(((points >= 0) & (points < [frame.shape[1], frame.shape[0]])).all())
        for r in range(n):  # bit b of a descriptor is bin b of its row
            bits = np.unpackbits(desc[r], bitorder="little")
            np.testing.assert_array_equal(np.flatnonzero(bits), indices[indptr[r]:indptr[r + 1]])
        with self.assertRaisesRegex(ValueError, "keypoints"):
            wmscene.keypoints(frame, keypoints=0)
        # keypoint_side: the frame enlarged 3 x (3 x 3 blocks) and reduced to its side is the frame.
        big = np.ascontiguousarray(np.repeat(np.repeat(frame, 3, axis=0), 3, axis=1))
        side = max(frame.shape[:2])
        big_points, big_desc = wmscene.keypoints(big, keypoints=200, keypoint_side=side)
        small_points, small_desc = wmscene.keypoints(frame, keypoints=200, keypoint_side=side)
        np.testing.assert_array_equal(big_desc, small_desc)
        np.testing.assert_allclose(big_points, 3 * small_points + 1, atol=1e-3)
        with self.assertRaisesRegex(ValueError, "keypoint_side"):
            wmscene.keypoints(frame, keypoint_side=5)
        # fast_threshold: a lower FAST threshold finds more corners; out of 1..255 is refused by name.
        low_points, _ = wmscene.keypoints(frame, keypoints=5000, fast_threshold=5)
        default_points, _ = wmscene.keypoints(frame, keypoints=5000)
        self.assertGreater(len(low_points), len(default_points))
        with self.assertRaisesRegex(ValueError, "fast_threshold"):
            wmscene.keypoints(frame, fast_threshold=0)
        # orb_levels / orb_scale: one level finds fewer corners than cv::ORB's 8 x 1.2 pyramid.
        one_level, _ = wmscene.keypoints(frame, keypoints=5000, orb_levels=1)
        self.assertLess(len(one_level), len(default_points))
        with self.assertRaisesRegex(ValueError, "orb_scale"):
            wmscene.keypoints(frame, orb_scale=1.0)

    def test_a_keypoint_model_is_built_and_runs(self):
        m = wmscene.build_model(WORK + "/train.csv", WORK + "/orb.h5", units="orb", keypoints=300,
                                labels=WORK + "/wm.csv", target="target")
        self.assertEqual(m.params["units"], "orb")
        self.assertEqual(m.params["keypoints"], 300)
        self.assertEqual(m.params["keypoint_side"], 720)
        self.assertEqual(m.params["fast_threshold"], 20)
        self.assertEqual((m.params["orb_levels"], m.params["orb_scale"]), (8, 1.2))
        self.assertGreater(len(m.percepts), 0)
        self.assertEqual(m.classifiers["max_chunks"], 0)  # keypoint units offer every percept present
        rt = wmscene.Runtime(wmscene.load_model(WORK + "/orb.h5"))
        row = rt.process(wmscene.load_image(self.test_frames[0]), source=self.test_frames[0])
        self.assertIn(row["decision"], ["target", "non-target"])
        for c in row["chunks"]:  # boxes in pixels, inside the frame
            x, y, w, h = c["bbox"]
            self.assertTrue(0 <= x and 0 <= y and x + w <= 240 and y + h <= 160, c)
        with self.assertRaisesRegex(ValueError, "units"):
            wmscene.build_model(WORK + "/train.csv", WORK + "/bad.h5", units="sift")
        # Keypoints are build_model's default, as build-model's; a window option needs windows.
        d = wmscene.build_model(WORK + "/train.csv", WORK + "/default.h5", keypoints=300)
        self.assertEqual(d.params["units"], "orb")
        with self.assertRaisesRegex(ValueError, "--bins.*--units windows"):
            wmscene.build_model(WORK + "/train.csv", WORK + "/bad.h5", bins="10x5x5")
        w = wmscene.build_model(WORK + "/train.csv", WORK + "/windows.h5", units="windows", bins="10x5x5",
                                device="scalar")
        self.assertEqual(w.params["units"], "windows")
        self.assertFalse(os.path.exists(WORK + "/bad.h5"))

    # ---- bad input -------------------------------------------------------------------------

    def test_bad_frames_raise_value_error(self):
        rt = wmscene.Runtime(wmscene.load_model(WORK + "/model.h5"), device="scalar")
        with self.assertRaisesRegex(ValueError, "dtype must be uint8"):
            rt.process(np.zeros((160, 240, 3), dtype=np.float32))
        with self.assertRaisesRegex(ValueError, "height x width x 3"):
            rt.process(np.zeros((160, 240), dtype=np.uint8))
        with self.assertRaisesRegex(ValueError, "height x width x 3"):
            wmscene.extract_features(np.zeros((160, 240, 4), dtype=np.uint8))
        with self.assertRaisesRegex(ValueError, "numpy array"):
            wmscene.extract_features([[1, 2, 3]])
        with self.assertRaises(ValueError):
            wmscene.extract_features(np.zeros((30, 30, 3), dtype=np.uint8), windw=15)
        with self.assertRaisesRegex(ValueError, "feedback"):
            rt.feedback(True)  # not learning

    def test_a_frame_smaller_than_a_window_gives_the_runtimes_message(self):
        tiny = np.full((8, 8, 3), 90, dtype=np.uint8)
        os.makedirs(WORK + "/tiny", exist_ok=True)
        write_ppm(WORK + "/tiny/tiny.ppm", tiny)
        r = subprocess.run([os.path.join(BIN, "runtime"), "--model", WORK + "/model.h5", "--input", WORK + "/tiny",
                            "--device", "scalar"], capture_output=True, text=True)
        self.assertEqual(r.returncode, 2, r.stderr)
        rt = wmscene.Runtime(wmscene.load_model(WORK + "/model.h5"), device="scalar")
        with self.assertRaises(ValueError) as caught:
            rt.process(tiny, source=WORK + "/tiny/tiny.ppm")
        message = str(caught.exception)
        self.assertIn("window", message)
        self.assertNotIn("\n", message)
        self.assertIn(message, r.stderr)

    def test_build_model_takes_the_chunk_filters_and_refuses_bad_values(self):
        m = wmscene.build_model(WORK + "/train.csv", WORK + "/persist.h5", device="scalar", seed=1,
                                max_df=0.9, min_persistence=0.5)
        self.assertTrue(os.path.getsize(WORK + "/persist.h5") > 0)
        self.assertGreater(len(m.percepts), 0)
        with self.assertRaisesRegex(ValueError, "--min-persistence"):
            wmscene.build_model(WORK + "/train.csv", WORK + "/bad.h5", device="scalar", min_persistence=1.5)
        with self.assertRaisesRegex(ValueError, "--percept-rows"):
            wmscene.build_model(WORK + "/train.csv", WORK + "/bad.h5", device="scalar", percept_rows="some")
        with self.assertRaisesRegex(ValueError, "--match-ratio"):
            wmscene.build_model(WORK + "/train.csv", WORK + "/bad.h5", device="scalar", match_ratio=1.5)
        with self.assertRaisesRegex(ValueError, "--landmark-share"):
            wmscene.build_model(WORK + "/train.csv", WORK + "/bad.h5", device="scalar", landmark_share=1.5)
        g = wmscene.build_model(WORK + "/train.csv", WORK + "/groups.h5", device="scalar", seed=1,
                                max_df=0.9, min_persistence=0.5, landmark_share=0.5, landmark_radius=0.3)
        self.assertGreater(len(g.percepts), 0)
        self.assertLessEqual(len(g.percepts), len(m.percepts))  # groups are unions of percepts
        with self.assertRaisesRegex(ValueError, "--wm-test-prior"):
            wmscene.build_model(WORK + "/train.csv", WORK + "/bad.h5", device="scalar", wm_test_prior="maybe")
        with self.assertRaisesRegex(ValueError, "--wm-test-prior"):  # a prior needs the reliable mode
            wmscene.build_model(WORK + "/train.csv", WORK + "/bad.h5", device="scalar", labels=WORK + "/wm.csv",
                                target="target", wm_mode="faithful", wm_test_prior=0.5)
        with self.assertRaisesRegex(ValueError, "--wm-vote-rule"):
            wmscene.build_model(WORK + "/train.csv", WORK + "/bad.h5", device="scalar", labels=WORK + "/wm.csv",
                                target="target", wm_vote_rule="median", wm_full_information=True)
        with self.assertRaisesRegex(ValueError, "--wm-threshold"):
            wmscene.build_model(WORK + "/train.csv", WORK + "/bad.h5", device="scalar", labels=WORK + "/wm.csv",
                                target="target", wm_threshold="median")
        with self.assertRaisesRegex(ValueError, "--svm-c"):
            wmscene.build_model(WORK + "/train.csv", WORK + "/bad.h5", device="scalar", labels=WORK + "/wm.csv",
                                target="target", baseline_threshold="cv", svm_c=-1.0)
        with self.assertRaisesRegex(ValueError, "--wm-solver"):
            wmscene.build_model(WORK + "/train.csv", WORK + "/bad.h5", device="scalar", labels=WORK + "/wm.csv",
                                target="target", wm_solver="exact")
        with self.assertRaisesRegex(ValueError, "--wm-ridge"):
            wmscene.build_model(WORK + "/train.csv", WORK + "/bad.h5", device="scalar", labels=WORK + "/wm.csv",
                                target="target", wm_ridge=0.0)
        with self.assertRaisesRegex(ValueError, "--wm-mean"):
            wmscene.build_model(WORK + "/train.csv", WORK + "/bad.h5", device="scalar", labels=WORK + "/wm.csv",
                                target="target", wm_mean="window")
        self.assertFalse(os.path.exists(WORK + "/bad.h5"))

    def test_a_missing_model_raises_value_error_naming_it(self):
        with self.assertRaisesRegex(ValueError, "no-such-model.h5"):
            wmscene.load_model(WORK + "/no-such-model.h5")

    # ---- imaging conditions ------------------------------------------------------------------

    def test_make_conditions_writes_what_the_executable_writes(self):
        out_py, out_cli = WORK + "/cond-py", WORK + "/cond-cli"
        for d in (out_py, out_cli):
            shutil.rmtree(d, ignore_errors=True)
        got = wmscene.make_conditions(WORK + "/test.csv", out_py, conditions=["dark", "noise=5"], rows="odd", seed=4)
        self.assertEqual(sorted(got), ["dark", "noise=5"])
        run("make-conditions", "--labels", WORK + "/test.csv", "--out", out_cli, "--conditions", "dark,noise=5",
            "--rows", "odd", "--seed", "4", "--log-level", "quiet")
        for c in ("dark", "noise=5"):
            with open(got[c]) as a, open(os.path.join(out_cli, c, "labels.csv")) as b:
                rows = a.read()
                self.assertEqual(rows, b.read(), c)
            names = [line.split(",")[0] for line in rows.splitlines()[1:]]
            self.assertEqual(len(names), 6, c)  # the odd rows of 12
            for n in names:
                with open(os.path.join(out_py, c, n), "rb") as a, open(os.path.join(out_cli, c, n), "rb") as b:
                    self.assertEqual(a.read(), b.read(), n)
        with self.assertRaisesRegex(ValueError, "sepia"):
            wmscene.make_conditions(WORK + "/test.csv", out_py, conditions=["sepia"])

    def test_apply_condition_follows_its_definition(self):
        frame = np.tile(np.arange(0, 250, 2, dtype=np.uint8)[None, :, None], (8, 1, 3))
        dark = wmscene.apply_condition(frame, "gain=0.5")
        self.assertEqual(dark.shape, frame.shape)
        self.assertLessEqual(np.abs(dark.astype(float) - frame * 0.5).max(), 0.501)
        a = wmscene.apply_condition(frame, "noise", seed=3)
        self.assertTrue(np.array_equal(a, wmscene.apply_condition(frame, "noise", seed=3)))
        self.assertFalse(np.array_equal(a, wmscene.apply_condition(frame, "noise", seed=4)))
        with self.assertRaisesRegex(ValueError, "gain=9"):
            wmscene.apply_condition(frame, "gain=9")

    # ---- evaluate ----------------------------------------------------------------------------

    def test_evaluate_gives_the_scores_of_the_evaluate_executable(self):
        args = dict(train_labels=WORK + "/wm.csv", test_labels=WORK + "/test.csv", target="target",
                    wm_sizes=[1, 2], wm_seeds=1, peers="hsv", device="scalar", seed=3)
        shutil.rmtree(WORK + "/report", ignore_errors=True)
        here = wmscene.evaluate(report=WORK + "/report", **args)
        for name in ("report.md", "pr-curves.png", "decisions.png"):
            self.assertTrue(os.path.getsize(os.path.join(WORK, "report", name)) > 0, name)
        cli = []
        for k, v in args.items():
            cli += ["--" + k.replace("_", "-"), ",".join(map(str, v)) if isinstance(v, list) else str(v)]
        there = json.loads(run("evaluate", *cli, "--json").stdout)
        self.assertEqual(here["protocol"], "two-pass")
        self.assertEqual(here["scored_frames"], 12)
        for name in ("wm1", "wm2", "perceptron", "svm"):
            a = here["targets"]["target"]["classifiers"][name]
            b = there["targets"]["target"]["classifiers"][name]
            self.assertEqual(a["confusion"], b["confusion"], name)
            self.assertEqual(a["balanced_accuracy"], b["balanced_accuracy"], name)
        self.assertEqual(here["targets"]["target"]["peers"]["hsv"]["confusion"],
                         there["targets"]["target"]["peers"]["hsv"]["confusion"])
        self.assertEqual(here["settings"], there["settings"])

    def test_evaluate_refuses_bad_options_with_value_error(self):
        with self.assertRaisesRegex(ValueError, "target"):  # the required option missing
            wmscene.evaluate(train_labels=WORK + "/wm.csv", test_labels=WORK + "/test.csv")
        with self.assertRaisesRegex(ValueError, "no-such-option"):
            wmscene.evaluate(target="target", no_such_option=1)
        with self.assertRaisesRegex(ValueError, "wm-sizes"):
            wmscene.evaluate(train_labels=WORK + "/wm.csv", test_labels=WORK + "/test.csv", target="target",
                             wm_sizes="1,x")


if __name__ == "__main__":
    unittest.main()
