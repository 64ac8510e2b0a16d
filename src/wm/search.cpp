// The selection: the enumeration order of contents, the plain argmax over every distinct
// type tuple and the pruned branch and bound tick() uses (both give the same choice).
#include "wm/working_memory.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include "util/error.hpp"

namespace wmscene::wm {

// ---------------------------------------------------------------------------------------------
uint64_t content_count(int n, int capacity) {
  uint64_t total = 0, perm = 1;
  for (int k = 0; k <= std::min(n, capacity); ++k) {
    total += perm;
    perm *= uint64_t(n - k);
  }
  return total;
}

std::vector<int> content_at(int n, int capacity, uint64_t r) {
  uint64_t perm = 1;
  int k = 0;
  for (; k <= std::min(n, capacity); ++k) {
    if (r < perm) break;
    r -= perm;
    perm *= uint64_t(n - k);
  }
  util::require(k <= std::min(n, capacity), "content_at", "index beyond the content count");
  std::vector<int> slots(static_cast<size_t>(k));
  std::vector<int> avail(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) avail[size_t(i)] = i;
  // perm = n!/(n-k)!; slot k-1 is the most significant digit (radix n), then k-2 (n-1), ...
  uint64_t block = perm;
  for (int j = k - 1, left = n; j >= 0; --j, --left) {
    block /= uint64_t(left);
    const size_t d = static_cast<size_t>(r / block);
    r %= block;
    slots[size_t(j)] = avail[d];
    avail.erase(avail.begin() + static_cast<long>(d));
  }
  return slots;
}

std::vector<int> WorkingMemory::greedy_choice(const std::vector<Chunk>& candidates,
                                              bool exhaustive, uint64_t* considered) const {
  std::vector<SlotCode> codes;
  codes.reserve(candidates.size() + contents_.size());
  for (auto& c : candidates) codes.push_back(code_of(c, "greedy_choice candidate"));
  for (auto& c : content_codes_) codes.push_back(c);
  uint64_t n = 0;
  auto r = choose(codes, exhaustive, &n);
  if (considered) *considered = n;
  return r;
}

std::vector<int> WorkingMemory::choose(const std::vector<SlotCode>& codes, bool exhaustive,
                                       uint64_t* considered_out) const {
  const int n = static_cast<int>(codes.size());
  const int kmax = std::min<int>(n, static_cast<int>(W_));
  // Group pool chunks with equal codes: equal codes give equal values, so the distinct
  // group tuples under the multiplicities cover every value.
  std::vector<std::vector<int>> members;  // pool indices per group, ascending
  bool all_hot = true;
  for (int i = 0; i < n; ++i) all_hot = all_hot && codes[size_t(i)].hot >= 0;
  if (all_hot) {  // group by the hot index
    std::vector<int> by_hot(C_, -1);
    for (int i = 0; i < n; ++i) {
      int& g = by_hot[size_t(codes[size_t(i)].hot)];
      if (g < 0) {
        g = static_cast<int>(members.size());
        members.emplace_back();
      }
      members[size_t(g)].push_back(i);
    }
  } else {
    std::map<std::vector<std::pair<int, double>>, int> seen;
    for (int i = 0; i < n; ++i) {
      auto it = seen.find(codes[size_t(i)].nz);
      if (it == seen.end()) {
        it = seen.emplace(codes[size_t(i)].nz, static_cast<int>(members.size())).first;
        members.emplace_back();
      }
      members[size_t(it->second)].push_back(i);
    }
  }
  const size_t G = members.size();
  std::vector<int> left(G);
  for (size_t g = 0; g < G; ++g) left[g] = static_cast<int>(members[g].size());
  std::vector<int> hot(G);
  std::vector<double> orw(G, 0.0);
  for (size_t g = 0; g < G; ++g) {
    hot[g] = codes[size_t(members[g][0])].hot;
    if (all_hot) orw[g] = small_w_[S_ + uint64_t(hot[g])];
  }
  if (all_hot && !exhaustive) return choose_hot_pruned(members, hot, orw, kmax, considered_out);
  const bool use_or = opt_.or_code != OrCode::kNone;

  // First chunk tuple of a group tuple in enumeration order, as its comparison key.
  auto first_key = [&](const std::vector<int>& gt, std::vector<int>& key) {
    key.assign(1, static_cast<int>(gt.size()));
    std::vector<size_t> used(G, 0);
    for (size_t j = gt.size(); j-- > 0;) key.push_back(members[size_t(gt[j])][used[size_t(gt[j])]++]);
  };
  double best = -std::numeric_limits<double>::infinity();
  std::vector<int> best_gt, cur, key_a, key_b;
  uint64_t considered = 0;
  auto offer = [&](double v) {
    ++considered;
    if (v > best) {
      best = v;
      best_gt = cur;
    } else if (v == best) {
      first_key(cur, key_a);
      first_key(best_gt, key_b);
      if (key_a < key_b) best_gt = cur;
    }
  };
  if (all_hot) {
    // Fast path: one weight lookup per content; OR part = sum of OR weights of the
    // distinct hot indices (groups are distinct hot indices here).
    cur.reserve(W_);
    auto dfs = [&](auto&& self, int depth, uint64_t prefix, double or_sum) -> void {
      const uint64_t unit = prefix * pow_[W_ - uint64_t(depth)] + empty_tail_[W_ - uint64_t(depth)];
      offer(conj_weight(unit) + or_sum);
      if (depth == kmax) return;
      for (size_t g = 0; g < G; ++g) {
        if (left[g] == 0) continue;
        const bool first_use = left[g] == static_cast<int>(members[g].size());
        --left[g];
        cur.push_back(static_cast<int>(g));
        self(self, depth + 1, prefix * (C_ + 1) + uint64_t(hot[g]),
             or_sum + (use_or && first_use ? orw[g] : 0.0));
        cur.pop_back();
        ++left[g];
      }
    };
    dfs(dfs, 0, 0, 0.0);
  } else {
    // General features: the value of each distinct group tuple from its sparse input.
    auto dfs = [&](auto&& self, int depth) -> void {
      std::vector<const SlotCode*> slots;
      for (int g : cur) slots.push_back(&codes[size_t(members[size_t(g)][0])]);
      offer(value_of(make_input(slots, false)));
      if (depth == kmax) return;
      for (size_t g = 0; g < G; ++g) {
        if (left[g] == 0) continue;
        --left[g];
        cur.push_back(static_cast<int>(g));
        self(self, depth + 1);
        cur.pop_back();
        ++left[g];
      }
    };
    dfs(dfs, 0);
  }
  first_key(best_gt, key_a);
  std::vector<int> chosen(key_a.rbegin(), key_a.rend() - 1);  // slots 0..k-1
  *considered_out = considered;
  return chosen;
}

// Branch and bound over the same group tuples as the plain enumeration of choose(): a subtree
// (every content extending a prefix) is skipped when an upper bound of its values is below the
// best value found, so only contents that cannot win or tie are left out. The values offered
// are computed exactly as in the plain enumeration (the same weight plus the same OR sum, added
// in the same order), and ties are resolved by the enumeration-order key, so the choice does
// not depend on the visiting order (children are visited best bound first).
std::vector<int> WorkingMemory::choose_hot_pruned(const std::vector<std::vector<int>>& members,
                                                  const std::vector<int>& hot,
                                                  const std::vector<double>& orw, int kmax,
                                                  uint64_t* considered_out) const {
  const size_t G = members.size();
  const bool use_or = opt_.or_code != OrCode::kNone;
  const uint64_t R = C_ + 1;
  std::vector<int> left(G), size(G), used(G, 0);
  for (size_t g = 0; g < G; ++g) left[g] = size[g] = static_cast<int>(members[g].size());
  // The largest OR addend (an OR weight, or 0 for a group already used).
  double or_pos = 0.0;
  if (use_or)
    for (size_t g = 0; g < G; ++g) or_pos = std::max(or_pos, orw[g]);
  // Floating-point addition is monotone, so adding or_pos r times bounds every OR sum of r
  // more slots computed from or_sum.
  auto or_upper = [&](double or_sum, int r) {
    if (use_or)
      for (; r > 0; --r) or_sum += or_pos;
    return or_sum;
  };

  double best = -std::numeric_limits<double>::infinity();
  int best_k = 0;
  std::vector<int> best_gt(W_ + 1), cur(W_ + 1), key_a(W_ + 1), key_b(W_ + 1);
  uint64_t considered = 0;
  // key[i] = pool index in slot k-1-i of the first chunk tuple of the group tuple gt.
  auto first_key = [&](const std::vector<int>& gt, int k, std::vector<int>& key) {
    for (int j = k - 1, i = 0; j >= 0; --j, ++i) {
      const size_t g = size_t(gt[size_t(j)]);
      key[size_t(i)] = members[g][size_t(used[g]++)];
    }
    for (int j = 0; j < k; ++j) used[size_t(gt[size_t(j)])] = 0;
  };
  auto offer = [&](double v, int k) {
    ++considered;
    if (v > best) {
      best = v;
      best_k = k;
      std::copy(cur.begin(), cur.begin() + k, best_gt.begin());
    } else if (v == best && k <= best_k) {
      bool less = k < best_k;
      if (!less) {
        first_key(cur, k, key_a);
        first_key(best_gt, k, key_b);
        less = std::lexicographical_compare(key_a.begin(), key_a.begin() + k, key_b.begin(),
                                            key_b.begin() + k);
      }
      if (less) {
        best_k = k;
        std::copy(cur.begin(), cur.begin() + k, best_gt.begin());
      }
    }
  };
  auto weight_at = [&](uint64_t unit, bool learned) {
    return learned ? conj_weight(unit) : initial_weight(S_ + unit);
  };
  struct Child {
    double bound, or_sum;
    int g;
    bool learned;
  };
  std::vector<uint64_t> leaf_unit(G);
  std::vector<double> leaf_or(G), leaf_w(G);
  std::vector<int> leaf_g(G);
  std::vector<std::vector<Child>> children(W_ + 1);
  for (auto& c : children) c.reserve(G);

  // learned: whether some weight under the prefix p may have changed (always for dense).
  auto visit = [&](auto&& self, int d, uint64_t p, double or_sum, bool learned) -> void {
    const uint64_t tail = W_ - uint64_t(d);
    offer(weight_at(p * pow_[tail] + empty_tail_[tail], learned) + or_sum, d);
    if (d == kmax) return;
    if (d + 1 == kmax) {  // the children are leaves: evaluate them directly
      const uint64_t t1 = tail - 1, base = p * R;
      size_t m = 0;
      for (size_t g = 0; g < G; ++g) {
        if (left[g] == 0) continue;
        leaf_unit[m] = S_ + (base + uint64_t(hot[g])) * pow_[t1] + empty_tail_[t1];
        leaf_or[m] = or_sum + (use_or && left[g] == size[g] ? orw[g] : 0.0);
        leaf_g[m++] = static_cast<int>(g);
      }
      if (learned)
        for (size_t i = 0; i < m; ++i) leaf_w[i] = weight(leaf_unit[i]);
      else  // a plain loop over the initial weights (vectorised)
        for (size_t i = 0; i < m; ++i) leaf_w[i] = initial_weight(leaf_unit[i]);
      considered += m;
      for (size_t i = 0; i < m; ++i) {
        const double v = leaf_w[i] + leaf_or[i];
        if (v < best) continue;
        cur[size_t(d)] = leaf_g[i];
        --considered;  // offer counts it again
        offer(v, d + 1);
      }
      return;
    }
    std::vector<Child>& ch = children[size_t(d)];
    ch.clear();
    for (size_t g = 0; g < G; ++g) {
      if (left[g] == 0) continue;
      const uint64_t pc = p * R + uint64_t(hot[g]);
      const double oc = or_sum + (use_or && left[g] == size[g] ? orw[g] : 0.0);
      bool lc = false;
      const double nb = prefix_bound(d + 1, pc, &lc);
      const double b = nb + or_upper(oc, kmax - d - 1);
      if (b < best) continue;
      ch.push_back({b, oc, static_cast<int>(g), lc});
    }
    std::sort(ch.begin(), ch.end(), [](const Child& a, const Child& b) {
      return a.bound > b.bound || (a.bound == b.bound && a.g < b.g);
    });
    for (size_t i = 0; i < ch.size(); ++i) {
      const Child c = ch[i];  // copy: deeper levels use their own vectors, but be plain
      if (c.bound < best) break;
      --left[size_t(c.g)];
      cur[size_t(d)] = c.g;
      self(self, d + 1, p * R + uint64_t(hot[size_t(c.g)]), c.or_sum, c.learned);
      ++left[size_t(c.g)];
    }
  };
  bool root_learned = false;
  prefix_bound(0, 0, &root_learned);
  visit(visit, 0, 0, 0.0, root_learned);

  first_key(best_gt, best_k, key_a);
  std::vector<int> chosen(static_cast<size_t>(best_k));
  for (int i = 0; i < best_k; ++i) chosen[size_t(best_k - 1 - i)] = key_a[size_t(i)];
  *considered_out = considered;
  return chosen;
}

}  // namespace wmscene::wm
