// Tunings shipped with the library, for the devices the project has measured
// (bench-features --tune; docs/performance.md "Tuning"). The user's tuning file wins over
// this table; an entry's driver "" matches any driver version.
#include "features/tuning.hpp"

namespace wmscene::features {

const std::vector<TuningEntry>& shipped_tunings() {
  static const std::vector<TuningEntry> table = [] {
    std::vector<TuningEntry> t;
    // PoCL on the 2-core AMD EPYC with AVX2 and FMA but no AVX-512 (2026-12-17): float8 Gabor
    // columns (the column pass keeps 16 accumulators, 4 a theta pair and 2 each for theta 0 and
    // pi/2: at float16 that is 32 AVX2 registers of the 16 there are, at float8 16) and bands
    // of 64 rows (a band's row planes, 9 x 736 x (64 + 44) floats = 2.9 MB instead of 13.9 MB
    // for a whole 720x480 frame, stay in cache between the row and the column pass, for 44 / 64
    // more row-pass rows). Each beat the default in its stage in all three bench-features
    // --tune runs (the last: Gabor 118 ms at float8, 73 ms with bands of 64; load average 6);
    // the work-group sizes the search kept at that load changed from run to run (noise) and
    // are left at the runtime's choice.
    // Not shipped (yet): the candidate above (gabor_vec 8, gabor_band 64) won its stage, but on
    // whole frames it measured equal to the defaults under load (median 197.7 against 196.0 ms
    // a 720x480 frame, three alternating runs each, load 6.6-7.5) and slower in a run at lower
    // load (154 against 111-115 ms, load 3.5-4.3). A default changes when a whole-frame
    // measurement on quiet cores says it is better: `bench-features --tune` writes it to the
    // user's tuning file meanwhile.

    // PoCL on the 2-core AMD EPYC with AVX-512 (`pthread-skylake-avx512-AMD EPYC`, 2026-12-18;
    // a Zen 4, family 25, by its AVX-512 and its caches; keyed on no processor, so it also serves
    // AVX-512 EPYCs without an entry of their own):
    // the tuner's entry (48 s). Histogram work-groups of 4 work-items: each holds its 16
    // windows' sort slots in 8 KiB of private memory, so a group's 32 KiB stay in the L1 data
    // cache where the runtime's larger groups did not (histograms 9.7 -> 5.0 ms a 720x480
    // frame); window texture groups of 64 (2.9 -> 2.2 ms). Whole frames, quiet cores (load
    // 1.1), three alternating bench-features runs each: 29.6 / 30.1 / 29.9 ms default, 24.2 /
    // 23.9 / 24.8 ms tuned (docs/performance.md).
    {
      TuningEntry e;
      e.key = {"Portable Computing Language", "pthread-skylake-avx512-AMD EPYC", "", "medium", ""};
      e.tuning.hist_wg = 4;
      e.tuning.texture_wg = 64;
      e.tuning.colsum_wg_x = 32;
      e.tuning.gabor_rows_wg_x = 4;
      e.tuned_ms = 23.89;
      e.default_ms = 29.84;
      t.push_back(e);
    }
    // PoCL on the 2-core AMD EPYC of family 26 (Zen 5) with AVX-512 (2026-12-24): PoCL names it
    // as it names the Zen 4 part above, so the entry is keyed on the processor family too
    // (DeviceKey::cpu). Here memory is what the engine waits for: bands of 128 rows (the row
    // planes stay in cache between the passes: the Gabor stage 22 -> 17 ms a 720x480 frame), four
    // output rows a column-pass work-item (a plane row loaded once for the four: 17 -> 15 ms), and
    // the column pass writing sums of 5-row blocks instead of the 40 magnitude planes (56.5 MB a
    // frame: the texture stage 5.0 -> 2.7 ms, and the Gabor stage 18.5 -> 14.4 ms in the same
    // runs). The tuner's first entry on this CPU with the last two added; bench-features
    // --compare, rotated rounds: 0.83-0.98 x the time with one row a work-item, and then
    // 0.73-0.87 x with the block sums (docs/performance.md "Tuning"). Tuned again after the
    // histogram and prepare kernels were rewritten (2026-12-24, second session): smaller groups
    // for the row and column passes and prepare, 0.92-0.97 x the time of the first entry in three
    // rotated runs. Since 2026-12-25 the window texture in one kernel (texture_rows 2, the new
    // default, which every entry here takes): the texture stage 2.1-2.3 -> 1.1-1.3 ms.
    {
      TuningEntry e;
      e.key = {"Portable Computing Language", "pthread-skylake-avx512-AMD EPYC", "", "medium", "AuthenticAMD family 26"};
      e.tuning.prepare_wg_x = 16;
      e.tuning.hist_wg = 4;
      e.tuning.gabor_band = 128;
      e.tuning.gabor_rows_wg_x = 8;
      e.tuning.gabor_cols_wg_x = 8, e.tuning.gabor_cols_wg_y = 4;
      e.tuning.gabor_cols_rows = 4;
      e.tuning.gabor_sums = 1;
      e.tuning.texture_wg = 256;
      e.tuned_ms = 21.9;
      e.default_ms = 34.9;
      t.push_back(e);
    }
    return t;
  }();
  return table;
}

}  // namespace wmscene::features
