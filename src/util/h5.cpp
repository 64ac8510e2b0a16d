#include "util/h5.hpp"

#include <type_traits>

#include "util/error.hpp"
#include "util/fs.hpp"

namespace wmscene::util::h5 {

using util::Error;
using util::InputError;

namespace {

struct QuietHdf5 {
  QuietHdf5() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }
};
void quiet() { static QuietHdf5 q; }

template <class T>
hid_t native_type() {
  if constexpr (std::is_same_v<T, int8_t>) return H5T_NATIVE_INT8;
  else if constexpr (std::is_same_v<T, uint8_t>) return H5T_NATIVE_UINT8;
  else if constexpr (std::is_same_v<T, uint16_t>) return H5T_NATIVE_UINT16;
  else if constexpr (std::is_same_v<T, int32_t>) return H5T_NATIVE_INT32;
  else if constexpr (std::is_same_v<T, int64_t>) return H5T_NATIVE_INT64;
  else if constexpr (std::is_same_v<T, uint64_t>) return H5T_NATIVE_UINT64;
  else if constexpr (std::is_same_v<T, float>) return H5T_NATIVE_FLOAT;
  else if constexpr (std::is_same_v<T, double>) return H5T_NATIVE_DOUBLE;
  else static_assert(sizeof(T) == 0, "unsupported HDF5 element type");
}

template <class T>
H5T_class_t type_class() {
  return std::is_floating_point_v<T> ? H5T_FLOAT : H5T_INTEGER;
}

hid_t check_write(hid_t id, const std::string& what) {
  if (id < 0) throw Error("HDF5: cannot " + what);
  return id;
}

Handle open_attr(hid_t obj, const std::string& name, const std::string& where) {
  quiet();
  if (H5Aexists(obj, name.c_str()) <= 0) throw InputError(where + ": attribute '" + name + "' is missing");
  Handle a(H5Aopen(obj, name.c_str(), H5P_DEFAULT));
  if (!a.valid()) throw InputError(where + ": attribute '" + name + "' cannot be opened");
  return a;
}

template <class T>
void write_attr_impl(hid_t obj, const std::string& name, const T* v, hsize_t n) {
  if (H5Aexists(obj, name.c_str()) > 0) H5Adelete(obj, name.c_str());
  Handle space(check_write(H5Screate_simple(1, &n, nullptr), "create attribute space"));
  Handle a(check_write(H5Acreate2(obj, name.c_str(), native_type<T>(), space.id(), H5P_DEFAULT, H5P_DEFAULT),
                       "create attribute " + name));
  if (H5Awrite(a.id(), native_type<T>(), v) < 0) throw Error("HDF5: cannot write attribute " + name);
}

template <class T>
std::vector<T> read_attr_array(hid_t obj, const std::string& name, const std::string& where, size_t max_len) {
  Handle a = open_attr(obj, name, where);
  Handle type(H5Aget_type(a.id()));
  if (H5Tget_class(type.id()) != type_class<T>())
    throw InputError(where + ": attribute '" + name + "' has the wrong type");
  Handle space(H5Aget_space(a.id()));
  const hssize_t n = H5Sget_simple_extent_npoints(space.id());
  if (n < 1 || static_cast<size_t>(n) > max_len)
    throw InputError(where + ": attribute '" + name + "' has a bad length");
  std::vector<T> v(static_cast<size_t>(n));
  if (H5Aread(a.id(), native_type<T>(), v.data()) < 0)
    throw InputError(where + ": attribute '" + name + "' cannot be read");
  return v;
}

}  // namespace

Handle& Handle::operator=(Handle&& o) noexcept {
  if (this != &o) {
    Handle tmp(std::move(*this));
    id_ = o.id_;
    o.id_ = -1;
  }
  return *this;
}

Handle::~Handle() {
  if (id_ < 0) return;
  switch (H5Iget_type(id_)) {
    case H5I_FILE: H5Fclose(id_); break;
    case H5I_GROUP: H5Gclose(id_); break;
    case H5I_DATASET: H5Dclose(id_); break;
    case H5I_DATASPACE: H5Sclose(id_); break;
    case H5I_DATATYPE: H5Tclose(id_); break;
    case H5I_ATTR: H5Aclose(id_); break;
    case H5I_GENPROP_LST: H5Pclose(id_); break;
    default: break;
  }
}

Handle create_file(const std::string& path) {
  quiet();
  Handle f(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT));
  if (!f.valid()) throw Error(path + ": cannot create HDF5 file");
  return f;
}

Handle create_memory_file(const std::string& name) {
  quiet();
  Handle fapl(check_write(H5Pcreate(H5P_FILE_ACCESS), "create a file access list"));
  if (H5Pset_fapl_core(fapl.id(), size_t(4) << 20, /*backing_store=*/0) < 0)
    throw Error(name + ": cannot select libhdf5's in-memory file driver");
  Handle f(H5Fcreate(name.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.id()));
  if (!f.valid()) throw Error(name + ": cannot create an HDF5 file in memory");
  return f;
}

std::vector<char> file_image(hid_t file, const std::string& what) {
  if (H5Fflush(file, H5F_SCOPE_GLOBAL) < 0) throw Error(what + ": cannot flush the HDF5 file");
  const ssize_t n = H5Fget_file_image(file, nullptr, 0);
  if (n <= 0) throw Error(what + ": cannot get the bytes of the HDF5 file");
  std::vector<char> bytes(static_cast<size_t>(n));
  if (H5Fget_file_image(file, bytes.data(), bytes.size()) != n)
    throw Error(what + ": cannot copy the bytes of the HDF5 file");
  return bytes;
}

Handle open_file(const std::string& path) {
  quiet();
  // A FIFO would block the open below until a writer appears (in the loaders' child: until
  // the timeout), a device would be read as a file.
  if (const std::string kind = special_file_kind(path); !kind.empty())
    throw InputError(path + ": is " + kind + ", not a regular file");
  FILE* probe = std::fopen(path.c_str(), "rb");
  if (probe == nullptr) throw InputError(path + ": cannot open (missing or unreadable)");
  std::fclose(probe);
  if (H5Fis_hdf5(path.c_str()) <= 0)
    throw InputError(path + ": not an HDF5 file (or truncated)");
  Handle f(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT));
  if (!f.valid()) throw InputError(path + ": cannot open as HDF5 (corrupt or truncated)");
  return f;
}

bool has(hid_t loc, const std::string& name) {
  quiet();
  return H5Lexists(loc, name.c_str(), H5P_DEFAULT) > 0;
}

Handle create_group(hid_t loc, const std::string& name) {
  return Handle(check_write(H5Gcreate2(loc, name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                            "create group " + name));
}

Handle open_group(hid_t loc, const std::string& name, const std::string& where) {
  if (!has(loc, name)) throw InputError(where + ": group '" + name + "' is missing");
  Handle g(H5Gopen2(loc, name.c_str(), H5P_DEFAULT));
  if (!g.valid()) throw InputError(where + ": '" + name + "' is not a readable group");
  return g;
}

bool has_attr(hid_t obj, const std::string& name) {
  quiet();
  return H5Aexists(obj, name.c_str()) > 0;
}

void write_attr(hid_t obj, const std::string& name, const std::string& value) {
  if (H5Aexists(obj, name.c_str()) > 0) H5Adelete(obj, name.c_str());
  Handle type(H5Tcopy(H5T_C_S1));
  H5Tset_size(type.id(), value.empty() ? 1 : value.size());
  H5Tset_strpad(type.id(), H5T_STR_NULLPAD);
  Handle space(H5Screate(H5S_SCALAR));
  Handle a(check_write(H5Acreate2(obj, name.c_str(), type.id(), space.id(), H5P_DEFAULT, H5P_DEFAULT),
                       "create attribute " + name));
  const std::string v = value.empty() ? std::string(1, '\0') : value;
  if (H5Awrite(a.id(), type.id(), v.data()) < 0) throw Error("HDF5: cannot write attribute " + name);
}
void write_attr(hid_t obj, const std::string& name, int64_t value) { write_attr_impl(obj, name, &value, 1); }
void write_attr(hid_t obj, const std::string& name, double value) { write_attr_impl(obj, name, &value, 1); }
void write_attr(hid_t obj, const std::string& name, const std::vector<double>& value) {
  write_attr_impl(obj, name, value.data(), value.size());
}

std::string read_attr_string(hid_t obj, const std::string& name, const std::string& where) {
  Handle a = open_attr(obj, name, where);
  Handle type(H5Aget_type(a.id()));
  if (H5Tget_class(type.id()) != H5T_STRING)
    throw InputError(where + ": attribute '" + name + "' is not a string");
  if (H5Tis_variable_str(type.id()) > 0)
    throw InputError(where + ": attribute '" + name + "' is a variable-length string (expected fixed)");
  const size_t n = H5Tget_size(type.id());
  if (n == 0 || n > (1u << 20)) throw InputError(where + ": attribute '" + name + "' has a bad length");
  std::string s(n, '\0');
  if (H5Aread(a.id(), type.id(), s.data()) < 0)
    throw InputError(where + ": attribute '" + name + "' cannot be read");
  s.resize(s.find('\0') == std::string::npos ? n : s.find('\0'));
  return s;
}

int64_t read_attr_int(hid_t obj, const std::string& name, const std::string& where) {
  auto v = read_attr_array<int64_t>(obj, name, where, 1);
  return v[0];
}

double read_attr_double(hid_t obj, const std::string& name, const std::string& where) {
  auto v = read_attr_array<double>(obj, name, where, 1);
  return v[0];
}

std::vector<double> read_attr_doubles(hid_t obj, const std::string& name, const std::string& where,
                                      size_t max_len) {
  return read_attr_array<double>(obj, name, where, max_len);
}

template <class T>
void write(hid_t loc, const std::string& name, const std::vector<T>& data,
           const std::vector<hsize_t>& dims) {
  hsize_t total = 1;
  for (auto d : dims) total *= d;
  if (total != data.size()) throw Error("HDF5: dataset " + name + ": dims do not match the data");
  Handle space(check_write(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr),
                           "create dataspace for " + name));
  Handle plist(H5Pcreate(H5P_DATASET_CREATE));
  if (total >= 4096) {
    std::vector<hsize_t> chunk(dims);
    hsize_t rest = 1 << 16;
    for (size_t i = chunk.size(); i-- > 0;) {
      chunk[i] = std::max<hsize_t>(1, std::min(chunk[i], rest));
      rest = std::max<hsize_t>(1, rest / chunk[i]);
    }
    H5Pset_chunk(plist.id(), static_cast<int>(chunk.size()), chunk.data());
    H5Pset_deflate(plist.id(), 1);
  }
  Handle ds(check_write(H5Dcreate2(loc, name.c_str(), native_type<T>(), space.id(), H5P_DEFAULT,
                                   plist.id(), H5P_DEFAULT),
                        "create dataset " + name));
  if (total > 0 && H5Dwrite(ds.id(), native_type<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()) < 0)
    throw Error("HDF5: cannot write dataset " + name);
}

template <class T>
std::vector<T> read(hid_t loc, const std::string& name, const std::string& where,
                    const std::vector<hsize_t>& expected_dims, std::vector<hsize_t>* dims_out,
                    size_t max_elems) {
  const std::string field = where + ":" + name;
  if (!has(loc, name)) throw InputError(field + ": dataset is missing");
  Handle ds(H5Dopen2(loc, name.c_str(), H5P_DEFAULT));
  if (!ds.valid()) throw InputError(field + ": is not a readable dataset");
  Handle type(H5Dget_type(ds.id()));
  if (H5Tget_class(type.id()) != type_class<T>())
    throw InputError(field + std::string(": wrong type (expected ") +
                     (std::is_floating_point_v<T> ? "float" : "integer") + ")");
  Handle space(H5Dget_space(ds.id()));
  const int rank = H5Sget_simple_extent_ndims(space.id());
  if (rank != static_cast<int>(expected_dims.size()))
    throw InputError(field + ": rank " + std::to_string(rank) + ", expected " +
                     std::to_string(expected_dims.size()));
  std::vector<hsize_t> dims(static_cast<size_t>(rank));
  H5Sget_simple_extent_dims(space.id(), dims.data(), nullptr);
  size_t total = 1;
  for (int i = 0; i < rank; ++i) {
    if (expected_dims[i] != kAny && dims[i] != expected_dims[i])
      throw InputError(field + ": dimension " + std::to_string(i) + " is " + std::to_string(dims[i]) +
                       ", expected " + std::to_string(expected_dims[i]));
    if (dims[i] != 0 && total > max_elems / dims[i]) throw InputError(field + ": too large");
    total *= dims[i];
  }
  if (total > max_elems) throw InputError(field + ": too large");
  // A hostile file can declare a huge dataset with little or no stored data (unallocated
  // chunks read as fill values, or compression far beyond deflate's ~1000:1): refuse it
  // before allocating.
  if (total > 0) {
    const double stored = static_cast<double>(H5Dget_storage_size(ds.id()));
    const double bytes = static_cast<double>(total) * static_cast<double>(H5Tget_size(type.id()));
    if (stored == 0 || bytes > stored * 1100.0 + 65536.0)
      throw InputError(field + ": declares " + std::to_string(total) + " values but the file holds " +
                       std::to_string(static_cast<long long>(stored)) + " bytes of them");
  }
  std::vector<T> v(total);
  if (total > 0 && H5Dread(ds.id(), native_type<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) < 0)
    throw InputError(field + ": cannot be read (corrupt, truncated or out-of-range values)");
  if (dims_out) *dims_out = dims;
  return v;
}

#define WMSCENE_H5_INSTANTIATE(T)                                                                 \
  template void write<T>(hid_t, const std::string&, const std::vector<T>&,                      \
                         const std::vector<hsize_t>&);                                          \
  template std::vector<T> read<T>(hid_t, const std::string&, const std::string&,                \
                                  const std::vector<hsize_t>&, std::vector<hsize_t>*, size_t);
WMSCENE_H5_INSTANTIATE(int8_t)
WMSCENE_H5_INSTANTIATE(uint8_t)
WMSCENE_H5_INSTANTIATE(uint16_t)
WMSCENE_H5_INSTANTIATE(int32_t)
WMSCENE_H5_INSTANTIATE(int64_t)
WMSCENE_H5_INSTANTIATE(uint64_t)
WMSCENE_H5_INSTANTIATE(float)
WMSCENE_H5_INSTANTIATE(double)
#undef WMSCENE_H5_INSTANTIATE

void write_strings(hid_t loc, const std::string& name, const std::vector<std::string>& v) {
  Handle type(H5Tcopy(H5T_C_S1));
  H5Tset_size(type.id(), H5T_VARIABLE);
  hsize_t n = v.size();
  Handle space(H5Screate_simple(1, &n, nullptr));
  Handle ds(check_write(H5Dcreate2(loc, name.c_str(), type.id(), space.id(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                        "create dataset " + name));
  std::vector<const char*> ptrs;
  for (const auto& s : v) ptrs.push_back(s.c_str());
  if (n > 0 && H5Dwrite(ds.id(), type.id(), H5S_ALL, H5S_ALL, H5P_DEFAULT, ptrs.data()) < 0)
    throw Error("HDF5: cannot write dataset " + name);
}

std::vector<std::string> read_strings(hid_t loc, const std::string& name, const std::string& where,
                                      size_t max_len) {
  const std::string field = where + ":" + name;
  if (!has(loc, name)) throw InputError(field + ": dataset is missing");
  Handle ds(H5Dopen2(loc, name.c_str(), H5P_DEFAULT));
  if (!ds.valid()) throw InputError(field + ": is not a readable dataset");
  Handle ftype(H5Dget_type(ds.id()));
  if (H5Tget_class(ftype.id()) != H5T_STRING || H5Tis_variable_str(ftype.id()) <= 0)
    throw InputError(field + ": expected variable-length strings");
  Handle space(H5Dget_space(ds.id()));
  if (H5Sget_simple_extent_ndims(space.id()) != 1) throw InputError(field + ": expected rank 1");
  const hssize_t n = H5Sget_simple_extent_npoints(space.id());
  if (n < 0 || static_cast<size_t>(n) > max_len) throw InputError(field + ": too large");
  std::vector<char*> ptrs(static_cast<size_t>(n), nullptr);
  Handle mtype(H5Tcopy(H5T_C_S1));
  H5Tset_size(mtype.id(), H5T_VARIABLE);
  if (n > 0 && H5Dread(ds.id(), mtype.id(), H5S_ALL, H5S_ALL, H5P_DEFAULT, ptrs.data()) < 0)
    throw InputError(field + ": cannot be read");
  std::vector<std::string> out;
  out.reserve(ptrs.size());
  for (char* p : ptrs) out.emplace_back(p ? p : "");
  if (n > 0) H5Dvlen_reclaim(mtype.id(), space.id(), H5P_DEFAULT, ptrs.data());
  return out;
}

}  // namespace wmscene::util::h5
