// PCD reader/writer. Own implementation (instead of pcl::io) so that core stays free of PCL and
// every malformed input ends in a PcdError instead of a partial read; tests check that PCL's
// own reader opens what we write and that we read PCL's files (the real clouds).
#include "tofgate/pcd_io.h"
#include "tofgate/enum_names.h"
#include "tofgate/numbers.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <locale>
#include <sstream>
#include <vector>

#include "tofgate/fs_util.h"
#include "tofgate/lzf.h"

namespace tofgate {

namespace {

struct Field {
  std::string name;
  int size = 4;
  char type = 'F';
  int count = 1;
  size_t offset = 0;  // byte offset inside an AoS record
};

struct Header {
  std::vector<Field> fields;
  int width = 0, height = 0;
  size_t points = 0;
  PcdEncoding encoding = PcdEncoding::Binary;
  size_t data_offset = 0;  // byte offset of the data section
  size_t record_size = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0, t = 0;
  long long index = -1;
  int amplitude_kind = -1;  ///< from our comment (amplitude=tof|luminance|none), or -1
};

[[noreturn]] void fail(const std::string& name, const std::string& what) { throw PcdError(name + ": " + what); }

std::vector<std::string> splitWs(const std::string& s) {
  std::istringstream is(s);
  is.imbue(std::locale::classic());  // (the process may run under any locale: the bytes never depend on it)
  return {std::istream_iterator<std::string>(is), std::istream_iterator<std::string>()};
}

long long toInt(const std::string& s, const std::string& name, const char* key) {
  try {
    size_t pos = 0;
    long long v = std::stoll(s, &pos);
    if (pos != s.size()) throw std::invalid_argument(s);
    return v;
  } catch (const std::exception&) {
    fail(name, std::string("bad ") + key + " value '" + s + "'");
  }
}

Header parseHeader(const std::string& bytes, const std::string& name) {
  Header h;
  size_t pos = 0;
  std::vector<std::string> sizes, types, counts;
  bool have_data = false, have_width = false, have_height = false;
  while (pos < bytes.size()) {
    size_t eol = bytes.find('\n', pos);
    if (eol == std::string::npos) fail(name, "header ends before DATA (truncated file?)");
    std::string line = bytes.substr(pos, eol - pos);
    pos = eol + 1;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    auto tok = splitWs(line);
    if (tok.empty()) continue;
    if (tok[0][0] == '#') {
      // Our own metadata comment; PCL and other readers skip comment lines.
      if (tok.size() >= 2 && tok[1] == "TOFGATE") {
        for (size_t i = 2; i < tok.size(); ++i) {
          auto eq = tok[i].find('=');
          if (eq == std::string::npos) continue;
          std::string k = tok[i].substr(0, eq);
          if (k == "amplitude") {
            const std::string a = tok[i].substr(eq + 1);
            h.amplitude_kind = a == "tof"         ? static_cast<int>(AmplitudeKind::Tof)
                               : a == "luminance" ? static_cast<int>(AmplitudeKind::Luminance)
                               : a == "none"      ? static_cast<int>(AmplitudeKind::None)
                                                  : -1;
            continue;
          }
          double v = 0;
          parseNumberPrefix(std::string_view(tok[i]).substr(eq + 1), &v);
          if (k == "fx") h.fx = v;
          else if (k == "fy") h.fy = v;
          else if (k == "cx") h.cx = v;
          else if (k == "cy") h.cy = v;
          else if (k == "t") h.t = v;
          else if (k == "index") h.index = static_cast<long long>(v);
        }
      }
      continue;
    }
    const std::string& key = tok[0];
    std::vector<std::string> rest(tok.begin() + 1, tok.end());
    if (key == "VERSION" || key == "VIEWPOINT") {
      continue;
    } else if (key == "FIELDS" || key == "COLUMNS") {
      h.fields.clear();
      for (auto& f : rest) h.fields.push_back(Field{f});
    } else if (key == "SIZE") {
      sizes = rest;
    } else if (key == "TYPE") {
      types = rest;
    } else if (key == "COUNT") {
      counts = rest;
    } else if (key == "WIDTH") {
      if (rest.empty()) fail(name, "WIDTH without a value");
      h.width = static_cast<int>(toInt(rest[0], name, "WIDTH"));
      have_width = true;
    } else if (key == "HEIGHT") {
      if (rest.empty()) fail(name, "HEIGHT without a value");
      h.height = static_cast<int>(toInt(rest[0], name, "HEIGHT"));
      have_height = true;
    } else if (key == "POINTS") {
      if (rest.empty()) fail(name, "POINTS without a value");
      h.points = static_cast<size_t>(toInt(rest[0], name, "POINTS"));
    } else if (key == "DATA") {
      if (rest.empty()) fail(name, "DATA without an encoding");
      if (!parsePcdEncoding(rest[0], &h.encoding)) fail(name, "unknown DATA encoding '" + rest[0] + "'");
      have_data = true;
      break;
    } else {
      fail(name, "unknown header line '" + key + "' (not a PCD file?)");
    }
  }
  if (!have_data) fail(name, "no DATA line (not a PCD file, or truncated)");
  h.data_offset = pos;
  if (h.fields.empty()) fail(name, "no FIELDS");
  if (sizes.size() != h.fields.size() || types.size() != h.fields.size())
    fail(name, "FIELDS, SIZE and TYPE have different lengths");
  if (!counts.empty() && counts.size() != h.fields.size()) fail(name, "FIELDS and COUNT have different lengths");
  size_t off = 0;
  for (size_t i = 0; i < h.fields.size(); ++i) {
    Field& f = h.fields[i];
    f.size = static_cast<int>(toInt(sizes[i], name, "SIZE"));
    if (types[i].size() != 1 || std::string("FUI").find(types[i][0]) == std::string::npos)
      fail(name, "bad TYPE '" + types[i] + "'");
    f.type = types[i][0];
    f.count = counts.empty() ? 1 : static_cast<int>(toInt(counts[i], name, "COUNT"));
    if (!(f.size == 1 || f.size == 2 || f.size == 4 || f.size == 8) || f.count < 1 || f.count > 4096)
      fail(name, "bad SIZE or COUNT for field " + f.name);
    if (f.type == 'F' && f.size != 4 && f.size != 8) fail(name, "float field of size " + sizes[i]);
    f.offset = off;
    off += static_cast<size_t>(f.size) * f.count;
  }
  h.record_size = off;
  if (!have_width) fail(name, "no WIDTH");
  if (!have_height) h.height = 1;
  if (h.width <= 0 || h.height <= 0 || h.width > 100000 || h.height > 100000)
    fail(name, "bad WIDTH x HEIGHT " + std::to_string(h.width) + "x" + std::to_string(h.height));
  size_t wh = static_cast<size_t>(h.width) * h.height;
  if (h.points == 0) h.points = wh;
  if (h.points != wh) fail(name, "POINTS " + std::to_string(h.points) + " != WIDTH*HEIGHT " + std::to_string(wh));
  return h;
}

int findField(const Header& h, const char* n) {
  for (size_t i = 0; i < h.fields.size(); ++i)
    if (h.fields[i].name == n) return static_cast<int>(i);
  return -1;
}

double readScalar(const std::uint8_t* p, const Field& f) {
  switch (f.type) {
    case 'F':
      if (f.size == 4) {
        float v;
        std::memcpy(&v, p, 4);
        return v;
      } else {
        double v;
        std::memcpy(&v, p, 8);
        return v;
      }
    case 'U':
      switch (f.size) {
        case 1: return *p;
        case 2: {
          std::uint16_t v;
          std::memcpy(&v, p, 2);
          return v;
        }
        case 4: {
          std::uint32_t v;
          std::memcpy(&v, p, 4);
          return v;
        }
        default: {
          std::uint64_t v;
          std::memcpy(&v, p, 8);
          return static_cast<double>(v);
        }
      }
    default:
      switch (f.size) {
        case 1: return static_cast<std::int8_t>(*p);
        case 2: {
          std::int16_t v;
          std::memcpy(&v, p, 2);
          return v;
        }
        case 4: {
          std::int32_t v;
          std::memcpy(&v, p, 4);
          return v;
        }
        default: {
          std::int64_t v;
          std::memcpy(&v, p, 8);
          return static_cast<double>(v);
        }
      }
  }
}

std::uint32_t readBits32(const std::uint8_t* p) {
  std::uint32_t v;
  std::memcpy(&v, p, 4);
  return v;
}

float luminanceOf(std::uint32_t rgba) {
  float r = (rgba >> 16) & 0xff, g = (rgba >> 8) & 0xff, b = rgba & 0xff;
  return 0.299f * r + 0.587f * g + 0.114f * b;  // ITU-R BT.601 luma
}

struct Layout {
  int ix, iy, iz, iint, irgb;
};

Layout layoutOf(const Header& h, const std::string& name) {
  Layout l{findField(h, "x"), findField(h, "y"), findField(h, "z"), findField(h, "intensity"), -1};
  if (l.ix < 0 || l.iy < 0 || l.iz < 0) fail(name, "fields x y z are required");
  l.irgb = findField(h, "rgb");
  if (l.irgb < 0) l.irgb = findField(h, "rgba");
  if (l.irgb >= 0 && h.fields[l.irgb].size != 4) fail(name, "rgb field must be 4 bytes");
  return l;
}

void finishFrame(Frame& f, const Header& h, const Layout& l) {
  f.amplitude_kind = l.iint >= 0 ? AmplitudeKind::Tof : l.irgb >= 0 ? AmplitudeKind::Luminance : AmplitudeKind::None;
  if (l.iint < 0 && l.irgb < 0) std::fill(f.amplitude.begin(), f.amplitude.end(), 1.0f);
  // tofgate writes every amplitude as `intensity`; its comment says what the values mean (an
  // infrared or luminance image must not come back as a ToF noise weight).
  if (l.iint >= 0 && h.amplitude_kind >= 0) f.amplitude_kind = static_cast<AmplitudeKind>(h.amplitude_kind);
  if (h.fx > 0 && h.fy > 0) f.intrinsics = CameraIntrinsics{h.fx, h.fy, h.cx, h.cy};
  f.timestamp_s = h.t;
  if (h.index >= 0) f.index = h.index;
  // Points with any non-finite coordinate are invalid as a whole.
  for (auto& p : f.points)
    if (!p.valid()) p = Point3f{};
}

// Gets one value of element 0 of field fi for point i from an AoS or SoA buffer.
struct Accessor {
  const Header& h;
  const std::uint8_t* base;
  bool soa;
  const std::uint8_t* ptr(int fi, size_t i) const {
    const Field& f = h.fields[fi];
    if (!soa) return base + i * h.record_size + f.offset;
    // SoA: field blocks one after another, each points*size*count bytes.
    size_t block = 0;
    for (int k = 0; k < fi; ++k) block += h.points * static_cast<size_t>(h.fields[k].size) * h.fields[k].count;
    return base + block + i * static_cast<size_t>(f.size) * f.count;
  }
};

void decodeBinary(Frame& f, const Header& h, const Layout& l, const std::uint8_t* data, bool soa) {
  Accessor a{h, data, soa};
  // Precompute block bases once (SoA) for speed.
  auto fieldBase = [&](int fi) { return a.ptr(fi, 0); };
  auto stride = [&](int fi) {
    return soa ? static_cast<size_t>(h.fields[fi].size) * h.fields[fi].count : h.record_size;
  };
  const std::uint8_t *bx = fieldBase(l.ix), *by = fieldBase(l.iy), *bz = fieldBase(l.iz);
  size_t sx = stride(l.ix), sy = stride(l.iy), sz = stride(l.iz);
  for (size_t i = 0; i < h.points; ++i) {
    f.points[i].x = static_cast<float>(readScalar(bx + i * sx, h.fields[l.ix]));
    f.points[i].y = static_cast<float>(readScalar(by + i * sy, h.fields[l.iy]));
    f.points[i].z = static_cast<float>(readScalar(bz + i * sz, h.fields[l.iz]));
  }
  if (l.iint >= 0) {
    const std::uint8_t* bi = fieldBase(l.iint);
    size_t si = stride(l.iint);
    for (size_t i = 0; i < h.points; ++i)
      f.amplitude[i] = static_cast<float>(readScalar(bi + i * si, h.fields[l.iint]));
  } else if (l.irgb >= 0) {
    const std::uint8_t* bc = fieldBase(l.irgb);
    size_t sc = stride(l.irgb);
    for (size_t i = 0; i < h.points; ++i) f.amplitude[i] = luminanceOf(readBits32(bc + i * sc));
  }
}

void decodeAscii(Frame& f, const Header& h, const Layout& l, const std::string& bytes, const std::string& name) {
  size_t pos = h.data_offset;
  size_t values_per_point = 0;
  for (auto& fl : h.fields) values_per_point += fl.count;
  std::vector<std::string> tok;
  for (size_t i = 0; i < h.points; ++i) {
    // Skip blank lines.
    std::string line;
    do {
      if (pos >= bytes.size())
        fail(name,
             "ascii data ends after " + std::to_string(i) + " of " + std::to_string(h.points) + " points (truncated)");
      size_t eol = bytes.find('\n', pos);
      if (eol == std::string::npos) eol = bytes.size();
      line = bytes.substr(pos, eol - pos);
      pos = eol + 1;
      tok = splitWs(line);
    } while (tok.empty());
    if (tok.size() < values_per_point)
      fail(name, "ascii point " + std::to_string(i) + " has " + std::to_string(tok.size()) + " values, expected " +
                     std::to_string(values_per_point));
    auto valueIndex = [&](int fi) {
      size_t k = 0;
      for (int j = 0; j < fi; ++j) k += h.fields[j].count;
      return k;
    };
    auto num = [&](int fi) -> double {
      const std::string& s = tok[valueIndex(fi)];
      double v = NAN;
      if (parseNumberPrefix(s, &v) == 0) fail(name, "bad number '" + s + "' at point " + std::to_string(i));
      return v;
    };
    f.points[i] = Point3f{static_cast<float>(num(l.ix)), static_cast<float>(num(l.iy)), static_cast<float>(num(l.iz))};
    if (l.iint >= 0) {
      f.amplitude[i] = static_cast<float>(num(l.iint));
    } else if (l.irgb >= 0) {
      double v = num(l.irgb);
      std::uint32_t bits;
      if (h.fields[l.irgb].type == 'F') {
        float fv = static_cast<float>(v);
        std::memcpy(&bits, &fv, 4);
      } else {
        bits = static_cast<std::uint32_t>(v);
      }
      f.amplitude[i] = luminanceOf(bits);
    }
  }
}

}  // namespace

namespace {
constexpr EnumName<PcdEncoding> kPcdEncodings[] = {{PcdEncoding::Ascii, "ascii"},
                                                   {PcdEncoding::Binary, "binary"},
                                                   {PcdEncoding::BinaryCompressed, "binary_compressed"}};
static_assert(std::size(kPcdEncodings) == static_cast<size_t>(PcdEncoding::BinaryCompressed) + 1);
}  // namespace

const char* toString(PcdEncoding e) { return enumName(kPcdEncodings, e, "binary_compressed"); }
bool parsePcdEncoding(const std::string& s, PcdEncoding* out) { return parseEnumName(kPcdEncodings, s, out); }

PcdInfo readPcdInfo(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, std::string("cannot open: ") + std::strerror(errno));
  std::string head(8192, '\0');
  in.read(&head[0], static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<size_t>(in.gcount()));
  Header h = parseHeader(head, path);
  PcdInfo info;
  info.width = h.width;
  info.height = h.height;
  info.points = h.points;
  info.encoding = h.encoding;
  for (auto& f : h.fields) info.fields += (info.fields.empty() ? "" : " ") + f.name;
  return info;
}

Frame parsePcd(const std::string& bytes, const std::string& name) {
  Header h = parseHeader(bytes, name);
  Layout l = layoutOf(h, name);
  const auto* data = reinterpret_cast<const std::uint8_t*>(bytes.data()) + h.data_offset;
  size_t avail = bytes.size() - h.data_offset;
  size_t need = h.points * h.record_size;
  // Check the data can be there before allocating the frame (a corrupt header must not make
  // us allocate gigabytes). ascii needs at least two bytes per value, compressed data at least
  // one byte per 264 of output (LZF's longest back reference).
  size_t values = 0;
  for (auto& fl : h.fields) values += static_cast<size_t>(fl.count);
  const size_t min_bytes = h.encoding == PcdEncoding::Ascii    ? h.points * values * 2
                           : h.encoding == PcdEncoding::Binary ? need
                                                               : need / 264;
  if (avail < min_bytes || h.points > (size_t(1) << 27))
    fail(name, "data section too short for " + std::to_string(h.points) + " points (truncated or corrupt)");
  Frame f(h.width, h.height);
  switch (h.encoding) {
    case PcdEncoding::Ascii: decodeAscii(f, h, l, bytes, name); break;
    case PcdEncoding::Binary:
      if (avail < need)
        fail(name,
             "binary data has " + std::to_string(avail) + " bytes, expected " + std::to_string(need) + " (truncated)");
      decodeBinary(f, h, l, data, false);
      break;
    case PcdEncoding::BinaryCompressed: {
      if (avail < 8) fail(name, "binary_compressed data is missing its size words (truncated)");
      std::uint32_t csize, usize;
      std::memcpy(&csize, data, 4);
      std::memcpy(&usize, data + 4, 4);
      if (usize != need)
        fail(name,
             "binary_compressed uncompressed size " + std::to_string(usize) + " != expected " + std::to_string(need));
      if (avail - 8 < csize)
        fail(name, "binary_compressed data has " + std::to_string(avail - 8) + " bytes, header says " +
                       std::to_string(csize) + " (truncated)");
      std::vector<std::uint8_t> raw(need);
      if (need > 0 && !lzf::decompress(data + 8, csize, raw.data(), need))
        fail(name, "binary_compressed data is corrupt (LZF decode failed)");
      decodeBinary(f, h, l, raw.data(), true);
      break;
    }
  }
  finishFrame(f, h, l);
  return f;
}

Frame readPcd(const std::string& path) {
  std::string bytes;
  std::string err;
  if (!readWholeFile(path, bytes, &err)) fail(path, err);
  return parsePcd(bytes, path);
}

std::string serializePcd(const Frame& frame, PcdEncoding encoding) {
  if (frame.width <= 0 || frame.height <= 0 || frame.points.size() != static_cast<size_t>(frame.width) * frame.height)
    throw PcdError("serializePcd: frame has inconsistent size");
  std::ostringstream hs;
  hs.imbue(std::locale::classic());  // '.' and no digit grouping, whatever the process's locale
  hs.precision(17);
  hs << "# .PCD v0.7 - Point Cloud Data file format\n";
  hs << "# TOFGATE index=" << frame.index << " t=" << frame.timestamp_s;
  if (frame.intrinsics.valid())
    hs << " fx=" << frame.intrinsics.fx << " fy=" << frame.intrinsics.fy << " cx=" << frame.intrinsics.cx
       << " cy=" << frame.intrinsics.cy;
  if (frame.amplitude_kind == AmplitudeKind::Luminance) hs << " amplitude=luminance";
  else if (frame.amplitude_kind == AmplitudeKind::None) hs << " amplitude=none";
  hs << "\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\n";
  hs << "WIDTH " << frame.width << "\nHEIGHT " << frame.height << "\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << frame.size()
     << "\nDATA " << toString(encoding) << "\n";
  std::string out = hs.str();
  const size_t n = frame.size();
  auto amp = [&](size_t i) { return i < frame.amplitude.size() ? frame.amplitude[i] : 0.0f; };
  if (encoding == PcdEncoding::Ascii) {
    std::ostringstream ds;
    ds.imbue(std::locale::classic());
    ds.precision(9);
    for (size_t i = 0; i < n; ++i) {
      const Point3f& p = frame.points[i];
      if (p.valid()) ds << p.x << ' ' << p.y << ' ' << p.z;
      else ds << "nan nan nan";
      ds << ' ' << amp(i) << '\n';
    }
    out += ds.str();
  } else if (encoding == PcdEncoding::Binary) {
    size_t start = out.size();
    out.resize(start + n * 16);
    char* d = &out[start];
    for (size_t i = 0; i < n; ++i) {
      const Point3f& p = frame.points[i];
      float rec[4] = {p.x, p.y, p.z, amp(i)};
      std::memcpy(d + i * 16, rec, 16);
    }
  } else {
    std::vector<std::uint8_t> soa(n * 16);
    for (size_t i = 0; i < n; ++i) {
      const Point3f& p = frame.points[i];
      float a = amp(i);
      std::memcpy(&soa[0 * n * 4 + i * 4], &p.x, 4);
      std::memcpy(&soa[1 * n * 4 + i * 4], &p.y, 4);
      std::memcpy(&soa[2 * n * 4 + i * 4], &p.z, 4);
      std::memcpy(&soa[3 * n * 4 + i * 4], &a, 4);
    }
    std::string c = lzf::compress(soa.data(), soa.size());
    std::uint32_t sizes[2] = {static_cast<std::uint32_t>(c.size()), static_cast<std::uint32_t>(soa.size())};
    out.append(reinterpret_cast<const char*>(sizes), 8);
    out += c;
  }
  return out;
}

void writePcd(const std::string& path, const Frame& frame, PcdEncoding encoding, bool atomic) {
  std::string bytes = serializePcd(frame, encoding);
  std::string err;
  bool ok = atomic ? writeFileAtomic(path, bytes, &err) : writeWholeFile(path, bytes, &err);
  if (!ok) throw PcdError(path + ": " + err);
}

}  // namespace tofgate
