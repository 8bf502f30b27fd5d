#include "tofgate/text_lines.h"

namespace tofgate {

bool TextLines::next(TextLine* line) {
  if (pos_ >= text_.size()) return false;
  std::size_t end = text_.find('\n', pos_);
  line->complete = end != std::string_view::npos;
  if (!line->complete) end = text_.size();
  line->text = text_.substr(pos_, end - pos_);
  if (!line->text.empty() && line->text.back() == '\r') line->text.remove_suffix(1);
  line->number = ++number_;
  pos_ = end + 1;
  return true;
}

std::vector<std::string_view> splitCells(std::string_view line, char sep) {
  std::vector<std::string_view> out;
  std::size_t a = 0;
  for (;;) {
    const std::size_t b = line.find(sep, a);
    out.push_back(line.substr(a, b == std::string_view::npos ? std::string_view::npos : b - a));
    if (b == std::string_view::npos) break;
    a = b + 1;
  }
  return out;
}

}  // namespace tofgate
