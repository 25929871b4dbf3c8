// mask_reader.cpp: MaskSource of mask_reader.h.
#include "core/prep/mask_reader.h"

#include <algorithm>
#include <cctype>
#include <map>
#include <optional>
#include <set>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "autodiff/error.h"

namespace pony::data {

bool natural_less(const std::string& a, const std::string& b) {
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    const bool da = std::isdigit((unsigned char)a[i]), db = std::isdigit((unsigned char)b[j]);
    if (da && db) {
      size_t ie = i, je = j;
      while (ie < a.size() && std::isdigit((unsigned char)a[ie])) ++ie;
      while (je < b.size() && std::isdigit((unsigned char)b[je])) ++je;
      // Compare by value without overflow: strip leading zeros, then length, then digits.
      size_t is = i, js = j;
      while (is + 1 < ie && a[is] == '0') ++is;
      while (js + 1 < je && b[js] == '0') ++js;
      if (ie - is != je - js) return ie - is < je - js;
      const int c = a.compare(is, ie - is, b, js, je - js);
      if (c != 0) return c < 0;
      if (ie - i != je - j) return ie - i < je - j;  // "01" after "1": keep the order total
      i = ie;
      j = je;
    } else {
      if (a[i] != b[j]) return (unsigned char)a[i] < (unsigned char)b[j];
      ++i;
      ++j;
    }
  }
  return a.size() - i < b.size() - j;
}

namespace {

bool is_png(const std::filesystem::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".png";
}

bool all_digits(const std::string& s) {
  return !s.empty() && s.size() <= 9 && std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isdigit(c); });
}

// "<frame>_<instance>" with both decimal, or nothing.
std::optional<std::pair<int64_t, int>> parse_per_instance(const std::string& stem) {
  const auto us = stem.find('_');
  if (us == std::string::npos || stem.find('_', us + 1) != std::string::npos) return std::nullopt;
  const std::string f = stem.substr(0, us), k = stem.substr(us + 1);
  if (!all_digits(f) || !all_digits(k)) return std::nullopt;
  return std::make_pair(int64_t(std::stoll(f)), std::stoi(k));
}

// Decodes a mask PNG to one grey channel (8- or 16-bit), checking type and size.
cv::Mat read_grey_mask(const std::filesystem::path& path, cv::Size expected) {
  cv::Mat m;
  try {
    m = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception&) {
    m.release();
  }
  PONY_CHECK(!m.empty(), "mask ", path.string(), " cannot be decoded (corrupt or not a PNG)");
  PONY_CHECK(m.depth() == CV_8U || m.depth() == CV_16U, "mask ", path.string(), " must be 8- or 16-bit, not depth ",
             m.depth());
  if (m.channels() == 3 || m.channels() == 4) {
    std::vector<cv::Mat> ch;
    cv::split(m, ch);
    const bool grey = cv::countNonZero(ch[0] != ch[1]) == 0 && cv::countNonZero(ch[0] != ch[2]) == 0;
    PONY_CHECK(grey, "mask ", path.string(),
               " is a colour image: expected grey instance ids (0 = background), convert palette or colour-coded "
               "labels to ids first");
    m = ch[0];
  }
  PONY_CHECK(m.channels() == 1, "mask ", path.string(), " has ", m.channels(), " channels, expected 1 (grey)");
  PONY_CHECK(m.size() == expected, "mask ", path.string(), " is ", m.cols, "x", m.rows, ", expected the video frame size ",
             expected.width, "x", expected.height);
  return m;
}

}  // namespace

MaskSource::MaskSource(const std::filesystem::path& dir) : dir_(dir) {
  PONY_CHECK(std::filesystem::exists(dir), "mask folder ", dir.string(), " does not exist");
  PONY_CHECK(std::filesystem::is_directory(dir), "mask folder ", dir.string(), " is not a directory");
  std::vector<std::filesystem::path> pngs;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    const auto name = e.path().filename().string();
    if (name.empty() || name[0] == '.' || !e.is_regular_file() || !is_png(e.path())) continue;
    pngs.push_back(e.path());
  }
  PONY_CHECK(!pngs.empty(), "mask folder ", dir.string(), " holds no .png masks");
  std::sort(pngs.begin(), pngs.end(), [](const auto& a, const auto& b) {
    return natural_less(a.filename().string(), b.filename().string());
  });

  bool per_instance = true;
  std::map<int64_t, std::vector<std::pair<int, std::filesystem::path>>> by_frame;
  for (const auto& p : pngs) {
    const auto parsed = parse_per_instance(p.stem().string());
    if (!parsed) {
      per_instance = false;
      break;
    }
    by_frame[parsed->first].emplace_back(parsed->second, p);
  }
  if (!per_instance) {
    layout_ = MaskLayout::kLabels;
    label_files_ = pngs;
    frame_count_ = int64_t(pngs.size());
    return;
  }
  layout_ = MaskLayout::kPerInstance;
  const int64_t first = by_frame.begin()->first, last = by_frame.rbegin()->first;
  frame_count_ = last - first + 1;
  // Guards the table below against names that are not frame numbers (e.g. timestamps).
  PONY_CHECK(frame_count_ <= 10000000, "mask folder ", dir.string(), ": per-instance frame numbers run from ", first,
             " to ", last, ", more frames than any video; name files <frame>_<instance>.png by frame index");
  files_by_frame_.resize(size_t(frame_count_));
  for (auto& [f, files] : by_frame) {
    std::sort(files.begin(), files.end());
    for (size_t i = 1; i < files.size(); ++i)
      PONY_CHECK(files[i].first != files[i - 1].first, "mask folder ", dir.string(), ": ", files[i - 1].second.string(),
                 " and ", files[i].second.string(), " name the same frame and instance");
    files_by_frame_[size_t(f - first)] = std::move(files);
  }
}

std::string MaskSource::describe(int64_t frame) const {
  if (layout_ == MaskLayout::kLabels) return label_files_.at(size_t(frame)).string();
  const auto& files = files_by_frame_.at(size_t(frame));
  if (files.empty()) return "(no mask files for frame " + std::to_string(frame) + " in " + dir_.string() + ")";
  std::string s;
  for (const auto& f : files) s += (s.empty() ? "" : ", ") + f.second.string();
  return s;
}

std::vector<InstanceMask> MaskSource::read(int64_t frame, cv::Size expected) const {
  PONY_CHECK(frame >= 0 && frame < frame_count_, "mask folder ", dir_.string(), ": no frame ", frame, " (", frame_count_,
             " frames)");
  std::vector<InstanceMask> out;
  if (layout_ == MaskLayout::kPerInstance) {
    for (const auto& [id, path] : files_by_frame_[size_t(frame)]) {
      cv::Mat m = read_grey_mask(path, expected);
      cv::Mat bin;
      if (m.depth() == CV_16U) m.convertTo(m, CV_8U, 1.0 / 257.0);
      cv::compare(m, 127, bin, cv::CMP_GT);
      if (cv::countNonZero(bin) > 0) out.push_back({id, bin});
    }
    return out;
  }
  const auto& path = label_files_[size_t(frame)];
  cv::Mat m = read_grey_mask(path, expected);
  double lo = 0, hi = 0;
  cv::minMaxLoc(m, &lo, &hi);
  if (m.depth() == CV_8U && hi == 255) {
    cv::Mat bin;
    cv::compare(m, 127, bin, cv::CMP_GT);
    out.push_back({1, bin});
    return out;
  }
  cv::Mat ids;
  m.convertTo(ids, CV_32S);
  std::set<int> present;
  for (int y = 0; y < ids.rows; ++y) {
    const int* row = ids.ptr<int>(y);
    for (int x = 0; x < ids.cols; ++x)
      if (row[x] != 0) present.insert(row[x]);
  }
  for (int id : present) {
    cv::Mat bin;
    cv::compare(ids, id, bin, cv::CMP_EQ);
    out.push_back({id, bin});
  }
  return out;
}

}  // namespace pony::data
