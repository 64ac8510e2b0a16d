// The perceptron and the linear SVM as HDF5 groups and in the wire form (persist.hpp).
#include "model/persist.hpp"
#include "util/error.hpp"
#include "util/h5.hpp"

namespace wmscene::model {

namespace h5 = util::h5;

namespace {
// Both baselines store one hyperparameter, the percepts, the weights and the bias: format tag
// and parameter name differ.
template <class B>
void save_linear(hid_t g, const B& b, const char* format, const char* param, double value) {
  h5::write_attr(g, "format", std::string(format));
  h5::write_attr(g, param, value);
  h5::write_strings(g, "percepts", b.percepts());
  h5::write(g, "weights", b.weights());
  h5::write(g, "bias", std::vector<double>{b.bias()});
}
template <class B>
B load_linear(hid_t g, const std::string& where, const std::string& format, const char* param) {
  const auto fmt = h5::read_attr_string(g, "format", where);
  util::require(fmt == format, where + " format", "'" + fmt + "' is not " + format);
  const double value = h5::read_attr_double(g, param, where);
  const auto percepts = h5::read_strings(g, "percepts", where);
  return B::from_stored(value, percepts, h5::read<double>(g, "weights", where, {percepts.size()}),
                        h5::read<double>(g, "bias", where, {1}), where);
}
template <class B>
void write_linear(util::wire::Writer& w, const B& b, double value) {
  w(value);
  w(b.percepts());
  w(b.weights());
  w(std::vector<double>{b.bias()});
}
template <class B>
B read_linear(util::wire::Reader& r, const std::string& where) {
  double value = 0;
  std::vector<std::string> percepts;
  std::vector<double> weights, bias;
  r(value);
  r(percepts);
  r(weights);
  r(bias);
  return B::from_stored(value, percepts, std::move(weights), bias, where);
}
}  // namespace

void save_perceptron(hid_t group, const baselines::Perceptron& p) {
  save_linear(group, p, "wmscene-perceptron", "alpha", p.options().alpha);
}
baselines::Perceptron load_perceptron(hid_t group, const std::string& where) {
  return load_linear<baselines::Perceptron>(group, where, "wmscene-perceptron", "alpha");
}
void save_svm(hid_t group, const baselines::LinearSvm& s) {
  save_linear(group, s, "wmscene-linear-svm", "c", s.options().c);
}
baselines::LinearSvm load_svm(hid_t group, const std::string& where) {
  return load_linear<baselines::LinearSvm>(group, where, "wmscene-linear-svm", "c");
}

void write_perceptron(util::wire::Writer& w, const baselines::Perceptron& p) {
  write_linear(w, p, p.options().alpha);
}
baselines::Perceptron read_perceptron(util::wire::Reader& r, const std::string& where) {
  return read_linear<baselines::Perceptron>(r, where);
}
void write_svm(util::wire::Writer& w, const baselines::LinearSvm& s) { write_linear(w, s, s.options().c); }
baselines::LinearSvm read_svm(util::wire::Reader& r, const std::string& where) {
  return read_linear<baselines::LinearSvm>(r, where);
}

}  // namespace wmscene::model
