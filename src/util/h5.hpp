// A small checked layer over the HDF5 C API. Every read names the field it reads and checks
// its type class, rank and size before allocating; every failure throws InputError (reads of
// a file given to us) or Error (writes).
#pragma once
#include <hdf5.h>

#include <cstdint>
#include <string>
#include <vector>

namespace wmscene::util::h5 {

// An owned hid_t (file, group, dataset, ...), closed with the right H5*close.
class Handle {
 public:
  Handle() = default;
  explicit Handle(hid_t id) : id_(id) {}
  Handle(Handle&& o) noexcept : id_(o.id_) { o.id_ = -1; }
  Handle& operator=(Handle&& o) noexcept;
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  ~Handle();
  hid_t id() const { return id_; }
  bool valid() const { return id_ >= 0; }

 private:
  hid_t id_ = -1;
};

// Creates (truncating) path for writing, through libhdf5's own file I/O (tests and tools;
// the model and features writers use create_memory_file + file_image + util::AtomicFile).
Handle create_file(const std::string& path);
// Creates an HDF5 file held in memory only (the core driver without a backing store); name is
// for messages. Nothing touches the disk until file_image() hands over the bytes, so the
// caller writes them itself and checks every write (util::AtomicFile).
Handle create_memory_file(const std::string& name);
// The complete bytes of an open file (flushed first); Error naming `what` on failure.
std::vector<char> file_image(hid_t file, const std::string& what);
// Opens path read-only; InputError naming the file when it is missing or not HDF5.
Handle open_file(const std::string& path);

bool has(hid_t loc, const std::string& name);  // a link of that name exists
Handle create_group(hid_t loc, const std::string& name);
// where: the file name and path for messages, e.g. "model.h5:/percepts".
Handle open_group(hid_t loc, const std::string& name, const std::string& where);

void write_attr(hid_t obj, const std::string& name, const std::string& value);
void write_attr(hid_t obj, const std::string& name, int64_t value);
void write_attr(hid_t obj, const std::string& name, double value);
void write_attr(hid_t obj, const std::string& name, const std::vector<double>& value);
std::string read_attr_string(hid_t obj, const std::string& name, const std::string& where);
int64_t read_attr_int(hid_t obj, const std::string& name, const std::string& where);
double read_attr_double(hid_t obj, const std::string& name, const std::string& where);
std::vector<double> read_attr_doubles(hid_t obj, const std::string& name, const std::string& where,
                                      size_t max_len = 1 << 20);
bool has_attr(hid_t obj, const std::string& name);

// Datasets of a fixed native type (supported T: int8/uint8/uint16/int32/int64/uint64/float/
// double), stored with the given dims (their product must equal data.size()). Large ones are
// chunked and deflate-compressed.
template <class T>
void write(hid_t loc, const std::string& name, const std::vector<T>& data,
           const std::vector<hsize_t>& dims);
template <class T>
void write(hid_t loc, const std::string& name, const std::vector<T>& data) {
  write(loc, name, data, {static_cast<hsize_t>(data.size())});
}

// Reads a dataset into T, converting from any stored type of the same class (integer or
// float). Checks rank == expected_dims.size(); each expected dim that is not kAny must match;
// the element count must not exceed max_elems. Returns the actual dims through dims_out.
constexpr hsize_t kAny = static_cast<hsize_t>(-1);
template <class T>
std::vector<T> read(hid_t loc, const std::string& name, const std::string& where,
                    const std::vector<hsize_t>& expected_dims,
                    std::vector<hsize_t>* dims_out = nullptr, size_t max_elems = size_t(1) << 31);

// Variable-length string datasets (1-D).
void write_strings(hid_t loc, const std::string& name, const std::vector<std::string>& v);
std::vector<std::string> read_strings(hid_t loc, const std::string& name, const std::string& where,
                                      size_t max_len = 1 << 24);

}  // namespace wmscene::util::h5
