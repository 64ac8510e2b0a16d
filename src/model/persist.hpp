// The persistence of the classifiers of a model: the working memory, the voter, the perceptron
// and the linear SVM, each as an HDF5 group (docs/model-format.md "/classifiers") and in the
// wire form of the isolated model loader (util/wire.hpp). The objects themselves know only
// their stored form (wm::StoredMemory, the from_stored factories); the layouts live here.
// Every load and read goes through the same checks and names where + the bad field.
#pragma once
#include <hdf5.h>

#include <string>

#include "baselines/baselines.hpp"
#include "util/wire.hpp"
#include "wm/voting.hpp"
#include "wm/working_memory.hpp"

namespace wmscene::model {

// ---- HDF5: into / from an open group ----
// The memory: options, feature names and weights (changed conjunctive weights only), format
// version 1 unless a learning change is on (then 2, with the learning state).
void save_memory(hid_t group, const wm::WorkingMemory& m);
wm::WorkingMemory load_memory(hid_t group, const std::string& where);
// The voter: its memory's group plus the percepts, the state value, the area levels and the
// rules (attributes vote_rule and full_information, read when has_rules: model format 4; older
// files have the paper's rules).
void save_voter(hid_t group, const wm::Voter& v);
wm::Voter load_voter(hid_t group, const std::string& where, bool has_rules);
void save_perceptron(hid_t group, const baselines::Perceptron& p);
baselines::Perceptron load_perceptron(hid_t group, const std::string& where);
void save_svm(hid_t group, const baselines::LinearSvm& s);
baselines::LinearSvm load_svm(hid_t group, const std::string& where);

// ---- the wire form (the same content; never stored) ----
void write_memory(util::wire::Writer& w, const wm::WorkingMemory& m);
wm::WorkingMemory read_memory(util::wire::Reader& r, const std::string& where);
void write_voter(util::wire::Writer& w, const wm::Voter& v);
wm::Voter read_voter(util::wire::Reader& r, const std::string& where);
void write_perceptron(util::wire::Writer& w, const baselines::Perceptron& p);
baselines::Perceptron read_perceptron(util::wire::Reader& r, const std::string& where);
void write_svm(util::wire::Writer& w, const baselines::LinearSvm& s);
baselines::LinearSvm read_svm(util::wire::Reader& r, const std::string& where);

}  // namespace wmscene::model
