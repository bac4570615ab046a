#include "gigapose/bop/results_csv.h"

#include <charconv>
#include <cmath>
#include <map>
#include <sstream>
#include <utility>

#include <Eigen/LU>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {
namespace {

std::string Trim(const std::string& s) {
  size_t a = 0, b = s.size();
  while (a < b && (s[a] == ' ' || s[a] == '\t' || s[a] == '\r')) ++a;
  while (b > a && (s[b - 1] == ' ' || s[b - 1] == '\t' || s[b - 1] == '\r')) --b;
  return s.substr(a, b - a);
}

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == sep) {
      out.push_back(cur);
      cur.clear();
    } else {
      cur.push_back(c);
    }
  }
  out.push_back(cur);
  return out;
}

std::vector<std::string> SplitSpaces(const std::string& s) {
  std::vector<std::string> out;
  std::istringstream in(s);
  std::string token;
  while (in >> token) out.push_back(token);
  return out;
}

struct LineContext {
  const std::string& name;
  int line;
};

double ParseDouble(const std::string& token, const LineContext& ctx, const char* field) {
  const std::string s = Trim(token);
  double value = 0;
  const char* begin = s.data();
  const char* end = s.data() + s.size();
  if (!s.empty() && *begin == '+') ++begin;
  auto [ptr, ec] = std::from_chars(begin, end, value);
  GP_CHECK(!s.empty() && ec == std::errc() && ptr == end)
      << "'" << ctx.name << "' line " << ctx.line << ": field " << field << " is not a number: '" << s << "'";
  GP_CHECK(std::isfinite(value)) << "'" << ctx.name << "' line " << ctx.line << ": field " << field
                                 << " is not finite: '" << s << "'";
  return value;
}

int ParseInt(const std::string& token, const LineContext& ctx, const char* field) {
  const std::string s = Trim(token);
  int value = 0;
  auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), value);
  GP_CHECK(!s.empty() && ec == std::errc() && ptr == s.data() + s.size())
      << "'" << ctx.name << "' line " << ctx.line << ": field " << field << " is not an integer: '" << s << "'";
  return value;
}

std::string Shortest(double v) {
  char buffer[64];
  auto [ptr, ec] = std::to_chars(buffer, buffer + sizeof(buffer), v);
  GP_CHECK(ec == std::errc()) << "cannot format " << v;
  return std::string(buffer, ptr);
}

}  // namespace

void BopResultsReadOptions::Check() const {
  GP_CHECK(orthonormal_tolerance > 0) << "orthonormal_tolerance must be positive, got " << orthonormal_tolerance;
  GP_CHECK(time_tolerance >= 0) << "time_tolerance must be >= 0, got " << time_tolerance;
}

BopResults ParseBopResults(const std::string& text, const std::string& name, const BopResultsReadOptions& options) {
  options.Check();
  BopResults results;
  std::istringstream in(text);
  std::string raw;
  int line_number = 0;
  int expected_fields = 0;
  std::map<std::pair<int, int>, std::pair<double, int>> image_times;  // (scene, im) -> (time, first line)
  while (std::getline(in, raw)) {
    ++line_number;
    const std::string line = Trim(raw);
    if (line.empty()) continue;
    const std::vector<std::string> fields = Split(line, ',');
    if (results.estimates.empty() && !results.has_header && Trim(fields[0]) == "scene_id") {
      results.has_header = true;
      GP_CHECK(fields.size() == 7 || fields.size() == 8)
          << "'" << name << "' line " << line_number << ": header must have 7 or 8 columns, got " << fields.size()
          << ": '" << line << "'";
      expected_fields = static_cast<int>(fields.size());
      results.has_instance_id = fields.size() == 8;
      continue;
    }
    const LineContext ctx{name, line_number};
    if (expected_fields == 0) {
      GP_CHECK(fields.size() == 7 || fields.size() == 8)
          << "'" << name << "' line " << line_number << ": expected 7 fields (scene_id,im_id,obj_id,score,R,t,time) "
          << "or 8 (+instance_id), got " << fields.size() << ": '" << line << "'";
      expected_fields = static_cast<int>(fields.size());
      results.has_instance_id = fields.size() == 8;
    }
    GP_CHECK(static_cast<int>(fields.size()) == expected_fields)
        << "'" << name << "' line " << line_number << ": expected " << expected_fields << " fields, got "
        << fields.size() << ": '" << line << "'";
    BopEstimate e;
    e.line = line_number;
    e.scene_id = ParseInt(fields[0], ctx, "scene_id");
    e.im_id = ParseInt(fields[1], ctx, "im_id");
    e.obj_id = ParseInt(fields[2], ctx, "obj_id");
    e.score = ParseDouble(fields[3], ctx, "score");
    const std::vector<std::string> r = SplitSpaces(fields[4]);
    GP_CHECK(r.size() == 9) << "'" << name << "' line " << line_number << ": R must have 9 numbers, got " << r.size()
                            << ": '" << Trim(fields[4]) << "'";
    for (int i = 0; i < 9; ++i) e.R(i / 3, i % 3) = ParseDouble(r[i], ctx, "R");
    const std::vector<std::string> t = SplitSpaces(fields[5]);
    GP_CHECK(t.size() == 3) << "'" << name << "' line " << line_number << ": t must have 3 numbers, got " << t.size()
                            << ": '" << Trim(fields[5]) << "'";
    for (int i = 0; i < 3; ++i) e.t[i] = ParseDouble(t[i], ctx, "t");
    e.time = ParseDouble(fields[6], ctx, "time");
    if (expected_fields == 8) e.instance_id = ParseInt(fields[7], ctx, "instance_id");
    const double deviation = (e.R * e.R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    const double det = e.R.determinant();
    GP_CHECK(deviation <= options.orthonormal_tolerance && det > 0)
        << "'" << name << "' line " << line_number << ": R is not a rotation (max |R R^T - I| = " << deviation
        << ", det = " << det << ", tolerance " << options.orthonormal_tolerance << "): '" << Trim(fields[4]) << "'";
    if (options.check_times) {
      auto key = std::make_pair(e.scene_id, e.im_id);
      auto it = image_times.find(key);
      if (it == image_times.end()) {
        image_times[key] = {e.time, line_number};
      } else {
        GP_CHECK(std::abs(it->second.first - e.time) <= options.time_tolerance)
            << "'" << name << "' line " << line_number << ": inconsistent time for scene " << e.scene_id << " image "
            << e.im_id << ": " << e.time << " here, " << it->second.first << " on line " << it->second.second
            << " (every row of an image must carry the same time)";
      }
    }
    results.estimates.push_back(e);
  }
  return results;
}

BopResults ReadBopResults(const std::string& path, const BopResultsReadOptions& options) {
  GP_CHECK(FileExists(path)) << "results file '" << path << "' does not exist";
  return ParseBopResults(ReadTextFile(path), path, options);
}

std::string FormatBopResults(const std::vector<BopEstimate>& estimates, bool header, bool with_instance_id) {
  std::string out;
  if (header) out += with_instance_id ? "scene_id,im_id,obj_id,score,R,t,time,instance_id\n"
                                      : "scene_id,im_id,obj_id,score,R,t,time\n";
  for (const BopEstimate& e : estimates) {
    out += std::to_string(e.scene_id) + "," + std::to_string(e.im_id) + "," + std::to_string(e.obj_id) + "," +
           Shortest(e.score) + ",";
    for (int i = 0; i < 9; ++i) out += (i ? " " : "") + Shortest(e.R(i / 3, i % 3));
    out += ",";
    for (int i = 0; i < 3; ++i) out += (i ? " " : "") + Shortest(e.t[i]);
    out += "," + Shortest(e.time);
    if (with_instance_id) out += "," + std::to_string(e.instance_id);
    out += "\n";
  }
  return out;
}

void WriteBopResults(const std::string& path, const std::vector<BopEstimate>& estimates, bool header,
                     bool with_instance_id) {
  WriteTextFile(path, FormatBopResults(estimates, header, with_instance_id));
}

}  // namespace gigapose
