#include "hgg/report.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <stdexcept>

#include "hgg/io.h"

namespace hgg {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

json read_json(const fs::path& file) { return read_json_file(file); }

json mean_std(const std::vector<double>& v) {
  if (v.empty()) return nullptr;
  double m = 0;
  for (double x : v) m += x;
  m /= static_cast<double>(v.size());
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  s = v.size() > 1 ? std::sqrt(s / static_cast<double>(v.size() - 1)) : 0.0;
  return {{"mean", m}, {"std", s}, {"n", v.size()}, {"values", v}};
}

const std::vector<std::string> kMethodOrder = {"pyramid", "pyramid-window", "gg",
                                               "som",     "dtw-1nn",        "linear"};
std::string method_title(const std::string& m) {
  if (m == "pyramid") return "pyramid";
  if (m == "pyramid-window") return "pyramid, fixed windows";
  if (m == "gg") return "GG";
  if (m == "som") return "SOM";
  if (m == "dtw-1nn") return "DTW 1-NN";
  if (m == "linear") return "linear";
  return m;
}

std::string pct(const json& ms) {
  if (ms.is_null()) return "–";
  // One run has no spread to show.
  if (ms["n"].get<int>() == 1) return fmt::format("{:.2f}", 100 * ms["mean"].get<double>());
  return fmt::format("{:.2f} ± {:.2f}", 100 * ms["mean"].get<double>(),
                     100 * ms["std"].get<double>());
}

// A method's runs, and its models per run when it trained several (model_seeds).
std::string runs_text(const json& x) {
  const int runs = x["runs"].get<int>();
  if (!x.contains("model_seeds")) return std::to_string(runs);
  return fmt::format("{} × {} seeds", runs, x["model_seeds"].get<int>());
}

// Its test accuracy over the runs, and with several model seeds a run what one seed moved.
std::string test_text(const json& x) {
  if (!x.contains("model_seeds")) return pct(x["test_accuracy"]);
  return fmt::format("{} (seed sd {:.2f})", pct(x["test_accuracy"]),
                     100 * x["seed_spread"].get<double>());
}

std::string html_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<')
      o += "&lt;";
    else if (c == '>')
      o += "&gt;";
    else if (c == '&')
      o += "&amp;";
    else if (c == '"')
      o += "&quot;";
    else
      o += c;
  }
  return o;
}

// --- SVG ---------------------------------------------------------------------------------------

// A perceptually ordered ramp (dark blue, teal, green, yellow) for values in [0, 1].
std::string ramp(double t) {
  if (!std::isfinite(t)) return "#ffffff";
  t = std::clamp(t, 0.0, 1.0);
  static const double stops[][3] = {
      {68, 1, 84}, {59, 82, 139}, {33, 145, 140}, {94, 201, 98}, {253, 231, 37}};
  const double x = t * 4;
  const int i = std::min(3, static_cast<int>(x));
  const double f = x - i;
  auto ch = [&](int k) {
    return static_cast<int>(std::lround(stops[i][k] + f * (stops[i + 1][k] - stops[i][k])));
  };
  return fmt::format("#{:02x}{:02x}{:02x}", ch(0), ch(1), ch(2));
}

std::string category_colour(int c) {
  static const char* palette[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
                                  "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
                                  "#aec7e8", "#ffbb78", "#98df8a", "#ff9896", "#c5b0d5",
                                  "#c49c94", "#f7b6d2", "#c7c7c7", "#dbdb8d", "#9edae5"};
  if (c < 0) return "#ffffff";
  return palette[c % 20];
}

std::string svg_open(double w, double h) {
  return fmt::format(
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{:.0f}\" height=\"{:.0f}\" viewBox=\"0 0 "
      "{:.0f} {:.0f}\" font-family=\"sans-serif\" font-size=\"11\">\n",
      w, h, w, h);
}

// Axis ticks at round values (steps of 1, 2 or 5 times a power of ten) covering [lo, hi], about
// `want` of them; with `integers`, never a fraction (grid coordinates, epochs).
std::vector<double> nice_ticks(double lo, double hi, bool integers, int want = 5) {
  if (!(hi > lo) || !std::isfinite(lo) || !std::isfinite(hi)) return {lo};
  const double raw = (hi - lo) / std::max(1, want - 1);
  const double power = std::pow(10.0, std::floor(std::log10(raw)));
  double step = power;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * power >= raw) {
      step = m * power;
      break;
    }
  if (integers) step = std::max(1.0, std::round(step));
  std::vector<double> out;
  for (double t = std::ceil(lo / step - 1e-9) * step; t <= hi + 1e-9 * step; t += step)
    out.push_back(std::abs(t) < 1e-12 * step ? 0.0 : t);
  return out;
}
std::string tick_text(double v) { return fmt::format("{:.4g}", v); }

// A vertical colour bar of the ramp at (x, y), `height` tall, from lo (bottom) to hi (top).
std::string colour_bar(double x, double y, double height, double lo, double hi,
                       const std::string& unit) {
  std::string s;
  const int steps = 16;
  for (int i = 0; i < steps; ++i)
    s +=
        fmt::format("<rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"10\" height=\"{:.2f}\" fill=\"{}\"/>",
                    x, y + height * i / steps, height / steps + 0.3, ramp(1.0 - (i + 0.5) / steps));
  s += fmt::format(
      "<rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"10\" height=\"{:.1f}\" fill=\"none\" "
      "stroke=\"#999\"/>\n",
      x, y, height);
  s += fmt::format("<text x=\"{:.1f}\" y=\"{:.1f}\" font-size=\"9\">{}{}</text>\n", x + 13, y + 8,
                   tick_text(hi), unit);
  s += fmt::format("<text x=\"{:.1f}\" y=\"{:.1f}\" font-size=\"9\">{}{}</text>\n", x + 13,
                   y + height, tick_text(lo), unit);
  return s;
}

// A confusion matrix: rows true, columns predicted, shaded by the row's share (the fraction of
// the true class predicted as each), that share written in as a percentage.
std::string confusion_svg(const std::vector<std::vector<long>>& m,
                          const std::vector<std::string>& names, const std::string& title) {
  const int n = static_cast<int>(m.size());
  const double cell = n > 12 ? 18 : 26, left = 130, top = 40;
  std::string s = svg_open(left + n * cell + 70, top + n * cell + 110);
  s += fmt::format("<text x=\"{}\" y=\"16\" font-weight=\"bold\">{}</text>\n", left,
                   html_escape(title));
  s += fmt::format("<text x=\"{}\" y=\"32\">predicted →</text>\n", left);
  s += fmt::format("<text x=\"{}\" y=\"32\" text-anchor=\"end\">true ↓</text>\n", left - 4);
  s += colour_bar(left + n * cell + 8, top, std::min(120.0, n * cell), 0, 100, " %");
  for (int i = 0; i < n; ++i) {
    long row = 0;
    for (long v : m[i]) row += v;
    s += fmt::format("<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{}</text>\n", left - 4,
                     top + i * cell + cell * 0.65, html_escape(names[i]));
    for (int j = 0; j < n; ++j) {
      const double f = row ? static_cast<double>(m[i][j]) / row : 0.0;
      s += fmt::format(
          "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"{}\" stroke=\"#eee\"/>",
          left + j * cell, top + i * cell, cell, cell, row ? ramp(f) : "#ffffff");
      if (m[i][j])
        s += fmt::format(
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" font-size=\"{}\" "
            "fill=\"{}\"><title>{} of {}</title>{:.0f}</text>",
            left + j * cell + cell / 2, top + i * cell + cell * 0.65, n > 12 ? 7 : 9,
            f > 0.6 ? "#000" : "#fff", m[i][j], row, 100 * f);
      s += "\n";
    }
  }
  for (int j = 0; j < n; ++j)
    s += fmt::format("<text transform=\"translate({},{}) rotate(60)\">{}</text>\n",
                     left + j * cell + cell / 3, top + n * cell + 6, html_escape(names[j]));
  return s + "</svg>\n";
}

// A grid of values (row-major), shaded from its minimum to its maximum.
std::string grid_svg(int rows, int cols, const std::vector<double>& v, const std::string& title) {
  const double cell = std::max(3.0, std::min(12.0, 300.0 / std::max(rows, cols)));
  double lo = INFINITY, hi = -INFINITY;
  for (double x : v) lo = std::min(lo, x), hi = std::max(hi, x);
  if (v.empty()) lo = hi = 0;
  // Column numbers above, row numbers to the left (0-based, as the model file's grid order).
  const double left = 30, top = 36;
  // Wide enough for the title as well as the grid and its colour bar.
  std::string s =
      svg_open(std::max(left + cols * cell + 70, 20 + 6.2 * title.size()), top + rows * cell + 40);
  s += fmt::format("<text x=\"10\" y=\"14\" font-weight=\"bold\">{}</text>\n", html_escape(title));
  for (double t : nice_ticks(0, cols - 1, true, 6))
    s += fmt::format("<text x=\"{:.1f}\" y=\"{}\" text-anchor=\"middle\" font-size=\"8\">{}</text>",
                     left + (t + 0.5) * cell, top - 3, tick_text(t));
  for (double t : nice_ticks(0, rows - 1, true, 6))
    s += fmt::format("<text x=\"{}\" y=\"{:.1f}\" text-anchor=\"end\" font-size=\"8\">{}</text>",
                     left - 3, top + (t + 0.5) * cell + 3, tick_text(t));
  s += fmt::format("<text x=\"{}\" y=\"{}\" font-size=\"9\">column →</text>", left, top - 13);
  s += fmt::format(
      "<text transform=\"translate(9,{:.1f}) rotate(-90)\" text-anchor=\"middle\" "
      "font-size=\"9\">row →</text>\n",
      top + rows * cell / 2);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      const double x = v[static_cast<std::size_t>(r * cols + c)];
      s += fmt::format(
          "<rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"{:.1f}\" height=\"{:.1f}\" fill=\"{}\"/>",
          left + c * cell, top + r * cell, cell, cell, ramp(hi > lo ? (x - lo) / (hi - lo) : 0.5));
    }
  s += colour_bar(left + cols * cell + 8, top, std::min(120.0, rows * cell), lo, hi, "");
  s += fmt::format("<text x=\"{}\" y=\"{:.1f}\" font-size=\"9\">{} × {} neurons</text>", left,
                   top + rows * cell + 16, rows, cols);
  return s + "\n</svg>\n";
}

// Trajectories (ordered vectors: row, column, row, column, ...) drawn over a U-matrix, the
// training one blue, the test one red, each starting at a dot.
std::string trajectory_svg(int rows, int cols, const std::vector<double>& u, const json& train,
                           const json& test, const std::string& title) {
  std::string s = grid_svg(rows, cols, u, title);
  s.erase(s.rfind("</svg>"));
  const double cell = std::max(3.0, std::min(12.0, 300.0 / std::max(rows, cols)));
  const double left = 30, top = 36;  // as grid_svg lays it out
  for (const auto& [p, colour] : {std::pair<const json&, const char*>{train, "#1f77b4"},
                                  std::pair<const json&, const char*>{test, "#d62728"}}) {
    if (!p.is_array() || p.size() < 2) continue;
    std::string pts;
    for (std::size_t i = 0; i + 1 < p.size(); i += 2)
      pts += fmt::format("{:.1f},{:.1f} ", left + (p[i + 1].get<double>() + 0.5) * cell,
                         top + (p[i].get<double>() + 0.5) * cell);
    s += fmt::format(
        "<polyline points=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"1.6\"/><circle "
        "cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"3\" fill=\"{}\"/>\n",
        pts, colour, left + (p[1].get<double>() + 0.5) * cell,
        top + (p[0].get<double>() + 0.5) * cell, colour);
  }
  s += fmt::format(
      "<text x=\"{}\" y=\"{:.1f}\" font-size=\"9\"><tspan fill=\"#1f77b4\">train</tspan> "
      "<tspan fill=\"#d62728\">test</tspan> (dot: first frame)</text>\n",
      left, top + rows * cell + 30);
  return s + "</svg>\n";
}

// Stick figures: a row per class of a few frames of one of its training sequences, in the
// frontal plane skeleton_figure projected them onto (metres, up is up).
std::string skeletons_svg(const json& sk, const std::vector<int>& labels,
                          const std::vector<std::string>& names) {
  const double cell = 70, left = 130, top = 30;
  std::size_t columns = 1;
  for (const auto& c : sk["classes"]) columns = std::max(columns, c["frames"].size());
  const std::size_t rows = sk["classes"].size();
  std::string s = svg_open(std::max(left + columns * cell + 10, 560.0), top + rows * cell + 10);
  s += "<text x=\"10\" y=\"16\" font-weight=\"bold\">A training sequence of each class, frames "
       "from its start to its end (frontal view)</text>\n";
  double y = top;
  for (const auto& c : sk["classes"]) {
    std::string name = std::to_string(c["label"].get<int>());
    for (std::size_t i = 0; i < labels.size(); ++i)
      if (labels[i] == c["label"].get<int>()) name = names[i];
    s += fmt::format(
        "<text x=\"{}\" y=\"{:.1f}\" text-anchor=\"end\" "
        "font-size=\"10\">{}<title>{}</title></text>\n",
        left - 6, y + cell / 2, html_escape(name), html_escape(c["sequence"].get<std::string>()));
    // One scale for the class's frames: its extent over all of them.
    double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
    for (const auto& f : c["frames"])
      for (std::size_t j = 0; j + 1 < f.size(); j += 2) {
        x0 = std::min(x0, f[j].get<double>()), x1 = std::max(x1, f[j].get<double>());
        y0 = std::min(y0, f[j + 1].get<double>()), y1 = std::max(y1, f[j + 1].get<double>());
      }
    const double extent = std::max({x1 - x0, y1 - y0, 1e-6});
    const double k = (cell - 10) / extent;
    double x = left;
    for (const auto& f : c["frames"]) {
      const double cx = x + cell / 2 - k * (x0 + x1) / 2, cy = y + cell / 2 + k * (y0 + y1) / 2;
      s += fmt::format(
          "<rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"{}\" height=\"{}\" fill=\"none\" "
          "stroke=\"#eee\"/>",
          x + 1, y + 1, cell - 2, cell - 2);
      for (const auto& b : sk["bones"]) {
        const auto a = b[0].get<std::size_t>(), e = b[1].get<std::size_t>();
        if (2 * std::max(a, e) + 1 >= f.size()) continue;
        s += fmt::format(
            "<line x1=\"{:.1f}\" y1=\"{:.1f}\" x2=\"{:.1f}\" y2=\"{:.1f}\" stroke=\"#333\" "
            "stroke-width=\"1.5\"/>",
            cx + k * f[2 * a].get<double>(), cy - k * f[2 * a + 1].get<double>(),
            cx + k * f[2 * e].get<double>(), cy - k * f[2 * e + 1].get<double>());
      }
      s += "\n";
      x += cell;
    }
    y += cell;
  }
  return s + "</svg>\n";
}

// Which class each neuron answers (white: none), with a legend.
std::string category_svg(int rows, int cols, const std::vector<int>& v,
                         const std::vector<int>& labels, const std::vector<std::string>& names,
                         const std::string& title) {
  const double cell = std::max(3.0, std::min(12.0, 300.0 / std::max(rows, cols)));
  std::map<int, int> index;
  for (std::size_t i = 0; i < labels.size(); ++i) index[labels[i]] = static_cast<int>(i);
  const double legend_x = cols * cell + 24;
  std::string s = svg_open(legend_x + 150, std::max(rows * cell + 40, 20.0 + 13 * labels.size()));
  s += fmt::format("<text x=\"10\" y=\"14\" font-weight=\"bold\">{}</text>\n", html_escape(title));
  s += fmt::format(
      "<rect x=\"10\" y=\"22\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#999\"/>",
      cols * cell, rows * cell);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      const int label = v[static_cast<std::size_t>(r * cols + c)];
      if (label < 0) continue;
      s += fmt::format(
          "<rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"{:.1f}\" height=\"{:.1f}\" fill=\"{}\"/>",
          10 + c * cell, 22 + r * cell, cell, cell, category_colour(index[label]));
    }
  for (std::size_t i = 0; i < labels.size(); ++i)
    s += fmt::format(
        "<rect x=\"{}\" y=\"{}\" width=\"9\" height=\"9\" fill=\"{}\"/><text x=\"{}\" y=\"{}\" "
        "font-size=\"9\">{}</text>\n",
        legend_x, 14 + 13 * i, category_colour(static_cast<int>(i)), legend_x + 13, 22 + 13 * i,
        html_escape(names[i]));
  return s + "\n</svg>\n";
}

struct Series {
  std::string name, colour;
  std::vector<double> x, y;
  bool points = false;
};

// A line chart with axes from the data's ranges.
std::string chart_svg(const std::vector<Series>& series, const std::string& title,
                      const std::string& xlabel, const std::string& ylabel, bool flip_y = false,
                      bool integer_x = false, bool integer_y = false) {
  std::size_t longest = 0;  // the legend's widest name sets the right margin
  for (const auto& ser : series) longest = std::max(longest, ser.name.size());
  const double right = std::max(110.0, 26 + 5.6 * static_cast<double>(longest));
  const double w = 310 + right, h = 260, left = 56, top = 28, bottom = 40;
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  for (const auto& s : series)
    for (std::size_t i = 0; i < s.x.size(); ++i)
      x0 = std::min(x0, s.x[i]), x1 = std::max(x1, s.x[i]), y0 = std::min(y0, s.y[i]),
      y1 = std::max(y1, s.y[i]);
  if (!std::isfinite(x0)) x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  if (x1 <= x0) x1 = x0 + 1;
  if (y1 <= y0) y1 = y0 + 1;
  auto px = [&](double x) { return left + (x - x0) / (x1 - x0) * (w - left - right); };
  auto py = [&](double y) {
    const double f = (y - y0) / (y1 - y0);
    return flip_y ? top + f * (h - top - bottom) : h - bottom - f * (h - top - bottom);
  };
  std::string s = svg_open(w, h);
  s += fmt::format("<text x=\"{}\" y=\"16\" font-weight=\"bold\">{}</text>\n", left,
                   html_escape(title));
  s += fmt::format(
      "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#999\"/>\n", left,
      top, w - left - right, h - top - bottom);
  s += fmt::format("<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>\n",
                   (left + w - right) / 2, h - 8, html_escape(xlabel));
  s += fmt::format(
      "<text transform=\"translate(14,{}) rotate(-90)\" text-anchor=\"middle\">{}</text>\n",
      (top + h - bottom) / 2, html_escape(ylabel));
  for (double t : nice_ticks(x0, x1, integer_x))
    s += fmt::format(
        "<line x1=\"{0:.1f}\" x2=\"{0:.1f}\" y1=\"{1}\" y2=\"{2}\" stroke=\"#999\"/><text "
        "x=\"{0:.1f}\" y=\"{3}\" text-anchor=\"middle\" font-size=\"9\">{4}</text>\n",
        px(t), h - bottom, h - bottom + 3, h - bottom + 12, tick_text(t));
  for (double t : nice_ticks(y0, y1, integer_y))
    s += fmt::format(
        "<line x1=\"{0}\" x2=\"{1}\" y1=\"{2:.1f}\" y2=\"{2:.1f}\" stroke=\"#999\"/><text "
        "x=\"{3}\" y=\"{4:.1f}\" text-anchor=\"end\" font-size=\"9\">{5}</text>\n",
        left - 3, left, py(t), left - 4, py(t) + 3, tick_text(t));
  int k = 0;
  for (const auto& ser : series) {
    std::string pts;
    for (std::size_t i = 0; i < ser.x.size(); ++i)
      pts += fmt::format("{:.1f},{:.1f} ", px(ser.x[i]), py(ser.y[i]));
    if (ser.points) {
      for (std::size_t i = 0; i < ser.x.size(); ++i)
        s += fmt::format("<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"2.5\" fill=\"{}\"/>",
                         px(ser.x[i]), py(ser.y[i]), ser.colour);
    } else {
      s += fmt::format(
          "<polyline points=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"1.2\" "
          "stroke-opacity=\"0.8\"/>\n",
          pts, ser.colour);
    }
    if (!ser.name.empty())
      s += fmt::format(
          "<rect x=\"{}\" y=\"{}\" width=\"10\" height=\"3\" fill=\"{}\"/><text x=\"{}\" y=\"{}\" "
          "font-size=\"10\">{}</text>\n",
          w - right + 8, top + 8 + 14 * k, ser.colour, w - right + 22, top + 12 + 14 * k,
          html_escape(ser.name)),
          ++k;
  }
  return s + "</svg>\n";
}

void write_text(const fs::path& file, const std::string& text) {
  fs::create_directories(file.parent_path());
  write_file_atomically(file, text);
}

std::vector<std::vector<long>> add_confusion(std::vector<std::vector<long>> a, const json& b) {
  if (a.empty()) return b.get<std::vector<std::vector<long>>>();
  for (std::size_t i = 0; i < a.size(); ++i)
    for (std::size_t j = 0; j < a.size(); ++j) a[i][j] += b[i][j].get<long>();
  return a;
}

}  // namespace

json aggregate_results(const fs::path& dir) {
  const json manifest = read_json(dir / "experiment.json");
  const json& spec = manifest.at("spec");
  std::vector<json> runs;
  if (fs::exists(dir / "runs"))
    for (const auto& entry : fs::recursive_directory_iterator(dir / "runs"))
      if (entry.is_regular_file() && entry.path().extension() == ".json")
        runs.push_back(read_json(entry.path()));
  if (runs.empty()) throw std::invalid_argument(fmt::format("{}: no finished runs", dir.string()));
  std::sort(runs.begin(), runs.end(), [](const json& a, const json& b) {
    return std::tuple(a["condition"].get<std::string>(), a["method"].get<std::string>(),
                      a["run"].get<int>()) < std::tuple(b["condition"].get<std::string>(),
                                                        b["method"].get<std::string>(),
                                                        b["run"].get<int>());
  });
  json out{{"experiment", spec.at("name")},
           {"description", spec.value("description", "")},
           {"seeds", manifest.value("seeds", 0)},
           {"reference", spec.value("reference", json::object())},
           {"baseline_reference", spec.value("baseline_reference", json::object())},
           {"conditions", json::array()},
           {"runs", json::array()}};
  if (fs::exists(dir / "timing.json")) out["timing"] = read_json(dir / "timing.json");
  // run_experiment writes timing.json once every job has finished, and never before.
  out["finished"] = out.contains("timing");
  out["run_files"] = runs.size();
  for (const auto& c : spec.at("conditions")) {
    const std::string label = c.at("label");
    json cond{{"label", label},
              {"dataset", c.at("dataset")},
              {"subset", c.value("subset", "all")},
              {"protocol", c.at("protocol")},
              {"set", c.value("set", json::array())},
              {"methods", json::object()}};
    std::map<std::string, std::vector<const json*>> by_method;
    for (const auto& r : runs)
      if (r["condition"] == label) by_method[r["method"].get<std::string>()].push_back(&r);
    if (by_method.empty()) continue;
    for (const auto& [method, rs] : by_method) {
      const json& first = *rs.front();
      cond["class_labels"] = first["class_labels"];
      cond["class_names"] = first["class_names"];
      const std::size_t k = first["class_labels"].size();
      std::vector<double> test, train, secs, l1, l2;
      std::vector<int> run_ids;  // test[i] is run run_ids[i]'s: for paired comparisons
      std::vector<std::vector<double>> pc_test(k), pc_train(k);
      std::vector<std::vector<long>> confusion;
      // A run of several model seeds (model_seeds) counts once, with its models' mean accuracy;
      // `seed_spread` keeps what the seed moved (each run's standard deviation, their mean).
      std::map<int, std::vector<double>> test_by_run, train_by_run;
      for (const json* r : rs) {
        test_by_run[r->value("run", -1)].push_back((*r)["test"]["accuracy"].get<double>());
        if (r->contains("train"))
          train_by_run[r->value("run", -1)].push_back((*r)["train"]["accuracy"].get<double>());
      }
      std::size_t model_seeds = 1;
      std::vector<double> spreads;
      for (const auto& [run, v] : test_by_run) {
        const json ms = mean_std(v);
        run_ids.push_back(run);
        test.push_back(ms["mean"].get<double>());
        model_seeds = std::max(model_seeds, v.size());
        if (v.size() > 1) spreads.push_back(ms["std"].get<double>());
      }
      for (const auto& [run, v] : train_by_run) train.push_back(mean_std(v)["mean"].get<double>());
      for (const json* r : rs) {
        secs.push_back((*r)["seconds"]["total"].get<double>());
        if ((*r)["seconds"].contains("layer1")) {
          l1.push_back((*r)["seconds"]["layer1"].get<double>());
          l2.push_back((*r)["seconds"]["layer2"].get<double>());
        }
        for (std::size_t i = 0; i < k; ++i) {
          const json& v = (*r)["test"]["per_class"][i];
          if (!v.is_null()) pc_test[i].push_back(v.get<double>());
          if (r->contains("train")) {
            const json& u = (*r)["train"]["per_class"][i];
            if (!u.is_null()) pc_train[i].push_back(u.get<double>());
          }
        }
        // The confusion counts each test sequence once: the runs' first models'.
        if (r->value("model_seed_index", 0) == 0)
          confusion = add_confusion(std::move(confusion), (*r)["test"]["confusion"]);
      }
      json pct_test = json::array(), pct_train = json::array();
      for (std::size_t i = 0; i < k; ++i) {
        pct_test.push_back(mean_std(pc_test[i]));
        pct_train.push_back(mean_std(pc_train[i]));
      }
      json m{{"run_ids", run_ids},
             {"test_accuracy", mean_std(test)},
             {"train_accuracy", mean_std(train)},
             {"per_class_test", pct_test},
             {"per_class_train", pct_train},
             {"confusion", confusion},
             {"seconds", mean_std(secs)},
             {"layer1_seconds", mean_std(l1)},
             {"layer2_seconds", mean_std(l2)}};
      m["runs"] = run_ids.size();
      if (model_seeds > 1) {
        m["model_seeds"] = model_seeds;
        m["models"] = rs.size();
        m["seed_spread"] = mean_std(spreads)["mean"];
      }
      if (first.contains("epochs")) m["epochs"] = first["epochs"];
      // Online recognition: the segmentation metrics, mean over the runs (folds).
      if (first.contains("stream")) {
        json st = json::object();
        for (const char* key : {"frame_accuracy", "segment_frame_accuracy", "f1_10", "f1_25",
                                "f1_50", "edit", "delay_median", "ms_per_frame"}) {
          std::vector<double> v;
          for (const json* r : rs) {
            const json& x = (*r)["stream"][key];
            if (x.is_object())
              v.push_back(x["f1"].get<double>());
            else if (x.is_number())
              v.push_back(x.get<double>());
          }
          st[key] = mean_std(v);
        }
        long missed = 0, actions = 0;
        for (const json* r : rs) {
          missed += (*r)["stream"]["missed"].get<long>();
          actions += (*r)["stream"]["actions"].get<long>();
        }
        st["missed"] = missed;
        st["actions"] = actions;
        st["synthetic"] = first["stream"].value("synthetic", false);
        m["stream"] = st;
      }
      if (first.contains("input")) m["input"] = first["input"];
      // Nested selection: each variant's inner (training-subject) accuracy over the runs, and
      // how often it was chosen. Runs of one condition list the same variants.
      if (first.contains("selection")) {
        const json& names = first["selection"]["variants"];
        json variants = json::array();
        for (std::size_t v = 0; v < names.size(); ++v) {
          std::vector<double> inner;
          int chosen = 0;
          for (const json* r : rs) {
            const json& sel = (*r)["selection"];
            if (sel["variants"] != names)
              throw std::invalid_argument(
                  fmt::format("{}: runs of {} / {} selected among different variants", dir.string(),
                              label, method));
            inner.push_back(sel["inner_accuracy"][v].get<double>());
            chosen += sel["chosen"] == names[v];
          }
          variants.push_back(
              {{"name", names[v]}, {"inner_accuracy", mean_std(inner)}, {"chosen", chosen}});
        }
        m["selection"] = {{"folds", first["selection"]["folds"]}, {"variants", variants}};
        if (first["selection"].contains("criterion"))  // stream conditions': not an accuracy
          m["selection"]["criterion"] = first["selection"]["criterion"];
        if (first["selection"].contains("inner_seeds"))  // select.first_seed > 0
          m["selection"]["inner_seeds"] = first["selection"]["inner_seeds"];
      }
      cond["methods"][method] = m;
    }
    // The paper's relative time: each architecture's share of GG + SOM training time.
    auto& ms = cond["methods"];
    if (ms.contains("gg") && ms.contains("som")) {
      const double g = ms["gg"]["seconds"]["mean"], s = ms["som"]["seconds"]["mean"];
      ms["gg"]["relative_time"] = g / (g + s);
      ms["som"]["relative_time"] = s / (g + s);
    }
    out["conditions"].push_back(cond);
  }
  for (const auto& r : runs) {
    json brief{{"condition", r["condition"]},
               {"method", r["method"]},
               {"run", r["run"]},
               {"split_seed", r["split_seed"]},
               {"fold", r["fold"]},
               {"model_seed_index", r.value("model_seed_index", 0)},
               {"test_accuracy", r["test"]["accuracy"]},
               {"seconds", r["seconds"]}};
    if (r.contains("train")) brief["train_accuracy"] = r["train"]["accuracy"];
    if (r.contains("validation")) brief["validation"] = r["validation"];
    if (r.contains("epochs")) brief["epochs"] = r["epochs"];
    out["runs"].push_back(brief);
  }
  return out;
}

namespace {

std::vector<std::string> methods_present(const json& cond) {
  std::vector<std::string> out;
  for (const auto& m : kMethodOrder)
    if (cond["methods"].contains(m)) out.push_back(m);
  return out;
}

std::string table4_md(const json& agg) {
  std::string s =
      "| condition | protocol | runs | method | input | test accuracy % | train accuracy % | "
      "epochs (layer 1 / 2) | training s (mean) | RT "
      "|\n|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& c : agg["conditions"])
    for (const auto& m : methods_present(c)) {
      const json& x = c["methods"][m];
      const std::string epochs = x.contains("epochs")
                                     ? fmt::format("{} / {}", x["epochs"]["layer1"].get<int>(),
                                                   x["epochs"]["layer2"].get<int>())
                                     : "–";
      const std::string rt = x.contains("relative_time")
                                 ? fmt::format("{:.2f}", x["relative_time"].get<double>())
                                 : "–";
      s += fmt::format(
          "| {} | {} | {} | {} | {} | {} | {} | {} | {:.2f} | {} |\n",
          c["label"].get<std::string>(), c["protocol"].get<std::string>(), runs_text(x),
          method_title(m), x.contains("input") ? x["input"].get<std::string>() : std::string("–"),
          test_text(x), pct(x["train_accuracy"]), epochs, x["seconds"]["mean"].get<double>(), rt);
    }
  return s;
}

std::string table4_csv(const json& agg) {
  std::string s =
      "condition,protocol,runs,method,test_mean,test_std,train_mean,train_std,epochs_layer1,epochs_"
      "layer2,seconds_mean,relative_time,input,model_seeds,seed_spread\n";
  for (const auto& c : agg["conditions"])
    for (const auto& m : methods_present(c)) {
      const json& x = c["methods"][m];
      auto f = [&](const char* key, const char* stat) {
        return x[key].is_null() ? std::string() : fmt::format("{}", x[key][stat].get<double>());
      };
      s += fmt::format(
          "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n", c["label"].get<std::string>(),
          c["protocol"].get<std::string>(), x["runs"].get<int>(), m, f("test_accuracy", "mean"),
          f("test_accuracy", "std"), f("train_accuracy", "mean"), f("train_accuracy", "std"),
          x.contains("epochs") ? std::to_string(x["epochs"]["layer1"].get<int>()) : "",
          x.contains("epochs") ? std::to_string(x["epochs"]["layer2"].get<int>()) : "",
          x["seconds"]["mean"].get<double>(),
          x.contains("relative_time") ? fmt::format("{}", x["relative_time"].get<double>()) : "",
          x.contains("input") ? "\"" + x["input"].get<std::string>() + "\"" : std::string(),
          x.value("model_seeds", 1),
          x.contains("seed_spread") ? fmt::format("{}", x["seed_spread"].get<double>()) : "");
    }
  return s;
}

std::string cell_pct(const json& v) {
  return v.is_null() ? "–" : fmt::format("{:.1f}", 100 * v["mean"].get<double>());
}

std::string table3_md(const json& agg) {
  std::string s;
  for (const auto& c : agg["conditions"]) {
    const auto ms = methods_present(c);
    s += fmt::format("\n**{}** ({}; per-class accuracy %, mean over runs)\n\n| class |",
                     c["label"].get<std::string>(), c["protocol"].get<std::string>());
    std::string sep = "|---|";
    for (const auto& m : ms) {
      const bool has_train = !c["methods"][m]["train_accuracy"].is_null();
      s += has_train ? fmt::format(" {} train | {} test |", method_title(m), method_title(m))
                     : fmt::format(" {} test |", method_title(m));
      sep += has_train ? "---|---|" : "---|";
    }
    s += "\n" + sep + "\n";
    for (std::size_t i = 0; i < c["class_names"].size(); ++i) {
      s += fmt::format("| {} |", c["class_names"][i].get<std::string>());
      for (const auto& m : ms) {
        const json& x = c["methods"][m];
        if (!x["train_accuracy"].is_null())
          s += fmt::format(" {} |", cell_pct(x["per_class_train"][i]));
        s += fmt::format(" {} |", cell_pct(x["per_class_test"][i]));
      }
      s += "\n";
    }
  }
  return s;
}

std::string table3_csv(const json& agg) {
  std::string s = "condition,class,method,train_mean,test_mean\n";
  for (const auto& c : agg["conditions"])
    for (const auto& m : methods_present(c))
      for (std::size_t i = 0; i < c["class_names"].size(); ++i) {
        const json& x = c["methods"][m];
        const json& tr = x["per_class_train"][i];
        const json& te = x["per_class_test"][i];
        s += fmt::format("{},{},{},{},{}\n", c["label"].get<std::string>(),
                         c["class_names"][i].get<std::string>(), m,
                         tr.is_null() ? "" : fmt::format("{}", tr["mean"].get<double>()),
                         te.is_null() ? "" : fmt::format("{}", te["mean"].get<double>()));
      }
  return s;
}

std::string confusion_csv(const json& c, const json& m) {
  std::string s = "true\\predicted";
  for (const auto& n : c["class_names"]) s += fmt::format(",{}", n.get<std::string>());
  s += "\n";
  for (std::size_t i = 0; i < c["class_names"].size(); ++i) {
    s += c["class_names"][i].get<std::string>();
    for (const auto& v : m["confusion"][i]) s += fmt::format(",{}", v.get<long>());
    s += "\n";
  }
  return s;
}

// The run file of `method` in condition `label` with the lowest run number ("" if none).
fs::path first_run_file(const fs::path& dir, const std::string& label, const std::string& method) {
  fs::path file;
  if (fs::is_directory(dir / "runs" / label))
    for (const auto& e : fs::directory_iterator(dir / "runs" / label)) {
      const std::string stem = e.path().stem().string();
      if (stem.rfind(method + "-run", 0) == 0 && (file.empty() || e.path() < file)) file = e.path();
    }
  return file;
}

// Online recognition: for the first fold of a stream condition, each held-out recording as a
// timeline, its true actions above what each method decided (the recogniser's closed segments,
// the fixed windows' runs), coloured by class. Empty for other conditions.
std::vector<std::pair<std::string, std::string>> stream_timelines(const fs::path& dir,
                                                                  const json& c) {
  std::vector<std::pair<std::string, std::string>> figs;
  if (c["protocol"] != "stream-loso") return figs;
  const std::string label = c["label"];
  const auto names = c["class_names"].get<std::vector<std::string>>();
  // The first fold's run of each method.
  std::vector<std::pair<std::string, json>> runs;
  for (const std::string m : {"pyramid", "pyramid-window", "dtw-1nn"}) {
    const fs::path file = first_run_file(dir, label, m);
    if (file.empty()) continue;
    json r = read_json(file);
    if (r.contains("stream")) runs.emplace_back(m, std::move(r));
  }
  if (runs.empty()) return figs;
  const json& recordings = runs.front().second["stream"]["recordings"];
  const double left = 170, width = 720, row = 14, gap = 6;
  for (std::size_t k = 0; k < recordings.size() && k < 4; ++k) {
    const json& rec = recordings[k];
    const double frames = std::max(1.0, rec["frames"].get<double>());
    const std::size_t rows = runs.size() + 1;
    std::set<int> used;
    const double legend_y = 30 + static_cast<double>(rows) * (row + gap) + 16;
    std::string body;
    auto bar = [&](const json& segments, double y, const std::string& who) {
      body += fmt::format("<text x=\"{:.0f}\" y=\"{:.1f}\" text-anchor=\"end\">{}</text>\n",
                          left - 6, y + row - 3, html_escape(who));
      body += fmt::format(
          "<rect x=\"{:.0f}\" y=\"{:.1f}\" width=\"{:.0f}\" height=\"{:.0f}\" fill=\"#f4f4f4\"/>\n",
          left, y, width, row);
      for (const auto& sg : segments) {
        const double a = sg[0].get<double>(), b = sg[1].get<double>() + 1;
        const int l = sg[2].get<int>();
        used.insert(l);
        body += fmt::format(
            "<rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"{:.1f}\" height=\"{:.0f}\" "
            "fill=\"{}\"><title>{} {}-{}</title></rect>\n",
            left + width * a / frames, y, std::max(0.5, width * (b - a) / frames), row,
            category_colour(l),
            html_escape(l >= 0 && l < static_cast<int>(names.size()) ? names[l] : "?"), a, b - 1);
      }
    };
    double y = 30;
    bar(rec["truth"], y, "true");
    for (const auto& [m, r] : runs) {
      y += row + gap;
      const json* mine = nullptr;
      for (const auto& other : r["stream"]["recordings"])
        if (other["id"] == rec["id"]) mine = &other;
      if (mine) bar((*mine)["segments"], y, method_title(m));
    }
    std::string legend;
    double x = left;
    for (const int l : used) {
      const std::string name = l >= 0 && l < static_cast<int>(names.size()) ? names[l] : "?";
      legend += fmt::format(
          "<rect x=\"{:.0f}\" y=\"{:.0f}\" width=\"10\" height=\"10\" fill=\"{}\"/>"
          "<text x=\"{:.0f}\" y=\"{:.0f}\">{}</text>\n",
          x, legend_y - 9, category_colour(l), x + 13, legend_y, html_escape(name));
      x += 13 + 7.0 * static_cast<double>(name.size()) + 12;
    }
    const std::string svg =
        svg_open(left + width + 20, legend_y + 12) +
        fmt::format(
            "<text x=\"{:.0f}\" y=\"16\" font-weight=\"bold\">{}: true and decided "
            "actions over its {:.0f} frames (grey: none)</text>\n",
            left, html_escape(rec["id"].get<std::string>()), frames) +
        body + legend + "</svg>\n";
    figs.emplace_back(fmt::format("{}-timeline-{}", label, rec["id"].get<std::string>()), svg);
  }
  return figs;
}

// Figures from run 0 of a condition's GG and SOM runs.
std::vector<std::pair<std::string, std::string>> condition_figures(const fs::path& dir,
                                                                   const json& c) {
  std::vector<std::pair<std::string, std::string>> figs;  // (file stem, svg)
  const std::string label = c["label"];
  const auto labels = c["class_labels"].get<std::vector<int>>();
  const auto names = c["class_names"].get<std::vector<std::string>>();
  for (const std::string m : {"gg", "som"}) {
    // The first run of the condition carries the figures.
    const fs::path file = first_run_file(dir, label, m);
    if (file.empty()) continue;
    const json r = read_json(file);
    if (!r.contains("figures")) continue;
    const json& f = r["figures"];
    const std::string who = method_title(m);
    for (const std::string layer : {"layer1", "layer2"}) {
      const json& g = f[layer];
      const int rows = g["rows"], cols = g["cols"];
      figs.emplace_back(fmt::format("{}-{}-{}-umatrix", label, m, layer),
                        grid_svg(rows, cols, g["u_matrix"].get<std::vector<double>>(),
                                 fmt::format("{} {} U-matrix", who, layer)));
      std::vector<double> hits;
      for (const auto& h : g["hits"]) hits.push_back(std::log1p(h.get<double>()));
      figs.emplace_back(
          fmt::format("{}-{}-{}-hits", label, m, layer),
          grid_svg(rows, cols, hits, fmt::format("{} {} hits (log 1+n, training)", who, layer)));
    }
    const json& l2 = f["layer2"];
    for (const std::string side : {"train", "test"})
      figs.emplace_back(
          fmt::format("{}-{}-cluster-map-{}", label, m, side),
          category_svg(l2["rows"], l2["cols"], f["cluster_map"][side].get<std::vector<int>>(),
                       labels, names,
                       fmt::format("{} layer 2: class each neuron answers ({})", who, side)));
    // One class's time-invariant patterns: the layer-1 trajectory (column, row) of each pattern.
    std::vector<Series> pats;
    for (const std::string side : {"train", "test"})
      for (const auto& p : f["patterns"][side]) {
        Series s{pats.empty() || pats.back().colour != (side == "train" ? "#1f77b4" : "#d62728")
                     ? (side == "train" ? "train" : "test")
                     : "",
                 side == "train" ? "#1f77b4" : "#d62728",
                 {},
                 {}};
        for (std::size_t i = 0; i + 1 < p.size(); i += 2) {
          s.y.push_back(p[i].get<double>());
          s.x.push_back(p[i + 1].get<double>());
        }
        pats.push_back(std::move(s));
      }
    std::string pattern_class;
    for (std::size_t i = 0; i < labels.size(); ++i)
      if (labels[i] == f["patterns"]["label"].get<int>()) pattern_class = names[i];
    figs.emplace_back(
        fmt::format("{}-{}-patterns", label, m),
        chart_svg(pats, fmt::format("{} patterns of '{}' on layer 1", who, pattern_class),
                  "layer-1 column", "layer-1 row", true, true, true));
    if (f.contains("skeletons") && f["skeletons"].is_object() &&
        std::none_of(figs.begin(), figs.end(),
                     [&](const auto& fig) { return fig.first == label + "-skeletons"; }))
      figs.emplace_back(label + "-skeletons", skeletons_svg(f["skeletons"], labels, names));
    // Training curves: each layer's quantisation and topographic error per epoch (runs written
    // before they were recorded have none).
    if (f.contains("training"))
      for (const std::string what : {"quantisation_error", "topographic_error"}) {
        std::vector<Series> curves;
        for (const auto& [layer, colour] :
             {std::pair<std::string, std::string>{"layer1", "#1f77b4"}, {"layer2", "#ff7f0e"}}) {
          const json& t = f["training"][layer];
          std::vector<double> y = t[what].get<std::vector<double>>();
          std::string name = layer;
          // The layers' quantisation errors differ by orders of magnitude (frames against
          // pattern vectors): each is drawn relative to its first epoch, its values named.
          if (what == "quantisation_error" && !y.empty() && y.front() > 0) {
            name = fmt::format("{} ({:.3g} → {:.3g})", layer, y.front(), y.back());
            const double first = y.front();
            for (double& v : y) v /= first;
          }
          curves.push_back({name, colour, t["epoch"].get<std::vector<double>>(), y});
        }
        figs.emplace_back(
            fmt::format("{}-{}-{}", label, m, what == "quantisation_error" ? "qe" : "te"),
            chart_svg(curves,
                      fmt::format("{}: {} per epoch", who,
                                  what == "quantisation_error" ? "quantisation error"
                                                               : "topographic error"),
                      "epoch",
                      what == "quantisation_error" ? "relative to epoch 1" : "fraction of inputs",
                      false, true, false));
      }
    // The class's first training and test trajectory drawn over layer 1's U-matrix.
    {
      const json& g = f["layer1"];
      const json& train = f["patterns"]["train"];
      const json& test = f["patterns"]["test"];
      figs.emplace_back(
          fmt::format("{}-{}-trajectory", label, m),
          trajectory_svg(
              g["rows"], g["cols"], g["u_matrix"].get<std::vector<double>>(),
              train.empty() ? json::array() : train[0], test.empty() ? json::array() : test[0],
              fmt::format("{}: a '{}' trajectory over the layer-1 U-matrix", who, pattern_class)));
    }
    if (m == "gg")  // one chart per layer: their steps differ by orders of magnitude
      for (const auto& [layer, colour] :
           {std::pair<std::string, std::string>{"layer1", "#1f77b4"}, {"layer2", "#ff7f0e"}}) {
        const json& g = f["growth"][layer];
        Series s{layer, colour, g["step"].get<std::vector<double>>(),
                 g["max_local_counter"].get<std::vector<double>>(), true};
        figs.emplace_back(
            fmt::format("{}-gg-growth{}", label, layer == "layer1" ? "" : "-layer2"),
            chart_svg({s}, fmt::format("GG {}: max local counter at each insertion", layer),
                      "adaptation step", "max local counter", false, true, true));
      }
  }
  return figs;
}

std::string accuracy_chart(const json& agg) {
  // Test accuracy by condition and method, as bars with the standard deviation.
  const double bar = 12, gap = 18, left = 150, top = 30;
  std::size_t rows = 0;
  for (const auto& c : agg["conditions"]) rows += methods_present(c).size();
  const double h = top + rows * bar + agg["conditions"].size() * gap + 40;
  std::string s = svg_open(left + 360, h);
  s += fmt::format(
      "<text x=\"{}\" y=\"16\" font-weight=\"bold\">Test accuracy (mean ± std over runs)</text>\n",
      left);
  double y = top;
  const double scale = 320;
  for (double f : {0.0, 0.25, 0.5, 0.75, 1.0})
    s += fmt::format(
        "<line x1=\"{0}\" x2=\"{0}\" y1=\"{1}\" y2=\"{2}\" stroke=\"#ddd\"/><text x=\"{0}\" "
        "y=\"{3}\" text-anchor=\"middle\" font-size=\"9\">{4:.0f}%</text>\n",
        left + f * scale, top, h - 30, h - 18, 100 * f);
  for (const auto& c : agg["conditions"]) {
    s += fmt::format("<text x=\"4\" y=\"{}\" font-weight=\"bold\">{}</text>\n", y + 9,
                     html_escape(c["label"].get<std::string>()));
    int k = 0;
    for (const auto& m : methods_present(c)) {
      const json& a = c["methods"][m]["test_accuracy"];
      const double mean = a["mean"], sd = a["std"];
      s += fmt::format("<text x=\"{}\" y=\"{}\" text-anchor=\"end\" font-size=\"10\">{}</text>",
                       left - 4, y + 9, method_title(m));
      s += fmt::format("<rect x=\"{}\" y=\"{}\" width=\"{:.1f}\" height=\"{}\" fill=\"{}\"/>", left,
                       y, mean * scale, bar - 2, category_colour(k++));
      s += fmt::format("<line x1=\"{:.1f}\" x2=\"{:.1f}\" y1=\"{}\" y2=\"{}\" stroke=\"#000\"/>",
                       left + (mean - sd) * scale, left + (mean + sd) * scale, y + bar / 2 - 1,
                       y + bar / 2 - 1);
      s += fmt::format("<text x=\"{:.1f}\" y=\"{}\" font-size=\"9\">{:.1f}</text>\n",
                       left + (mean + sd) * scale + 4, y + 9, 100 * mean);
      y += bar;
    }
    y += gap;
  }
  return s + "</svg>\n";
}

// Test accuracy per class, the condition's methods side by side (mean over runs).
std::string per_class_chart(const json& c) {
  const auto names = c["class_names"].get<std::vector<std::string>>();
  const auto methods = methods_present(c);
  const double bar = 5, gap = 6, left = 130, top = 44, scale = 300;
  const double h = top + names.size() * (methods.size() * bar + gap) + 30;
  std::string s = svg_open(left + scale + 110, h);
  s += fmt::format(
      "<text x=\"{}\" y=\"16\" font-weight=\"bold\">Test accuracy per class (mean over "
      "runs)</text>\n",
      left);
  for (std::size_t k = 0; k < methods.size(); ++k)
    s += fmt::format(
        "<rect x=\"{}\" y=\"{}\" width=\"10\" height=\"6\" fill=\"{}\"/><text x=\"{}\" "
        "y=\"{}\" font-size=\"9\">{}</text>",
        left + 90 * k, 24, category_colour(static_cast<int>(k)), left + 90 * k + 13, 30,
        method_title(methods[k]));
  for (double f : {0.0, 0.25, 0.5, 0.75, 1.0})
    s += fmt::format(
        "<line x1=\"{0}\" x2=\"{0}\" y1=\"{1}\" y2=\"{2}\" stroke=\"#ddd\"/><text x=\"{0}\" "
        "y=\"{3}\" text-anchor=\"middle\" font-size=\"9\">{4:.0f}%</text>\n",
        left + f * scale, top - 4, h - 26, h - 14, 100 * f);
  double y = top;
  for (std::size_t i = 0; i < names.size(); ++i) {
    s += fmt::format("<text x=\"{}\" y=\"{:.1f}\" text-anchor=\"end\" font-size=\"9\">{}</text>",
                     left - 4, y + methods.size() * bar / 2 + 3, html_escape(names[i]));
    for (std::size_t k = 0; k < methods.size(); ++k) {
      const json& v = c["methods"][methods[k]]["per_class_test"][i];
      if (!v.is_null() && v.contains("mean"))
        s += fmt::format(
            "<rect x=\"{}\" y=\"{:.1f}\" width=\"{:.1f}\" height=\"{}\" fill=\"{}\"><title>{} "
            "{}: {:.1f} %</title></rect>",
            left, y, v["mean"].get<double>() * scale, bar - 0.5,
            category_colour(static_cast<int>(k)), method_title(methods[k]), html_escape(names[i]),
            100 * v["mean"].get<double>());
      y += bar;
    }
    y += gap;
    s += "\n";
  }
  return s + "</svg>\n";
}

// Each run's test accuracy (a loso fold is one held-out subject), method beside method: a table
// and a plot. Empty for a condition of one run.
std::pair<std::string, std::string> per_run_results(const json& agg, const json& c) {
  const std::string label = c["label"];
  const auto methods = methods_present(c);
  // Each method's runs as the aggregate has them (a run of several model seeds at its mean).
  std::map<int, std::map<std::string, double>> by_run;
  for (const auto& m : methods) {
    const json& x = c["methods"][m];
    for (std::size_t i = 0; i < x["run_ids"].size(); ++i)
      by_run[x["run_ids"][i].get<int>()][m] = 100 * x["test_accuracy"]["values"][i].get<double>();
  }
  std::map<int, int> fold_of;
  for (const auto& r : agg["runs"])
    if (r["condition"] == label) fold_of[r["run"].get<int>()] = r["fold"].get<int>();
  if (by_run.size() < 2) return {};
  const bool folds = c["protocol"] != "rand25";
  std::string md = std::string("| ") + (folds ? "fold" : "seed");
  for (const auto& m : methods) md += " | " + method_title(m) + " %";
  md += " |\n|---";
  for (std::size_t k = 0; k < methods.size(); ++k) md += "|---";
  md += "|\n";
  std::vector<Series> series;
  for (std::size_t k = 0; k < methods.size(); ++k)
    series.push_back(
        {method_title(methods[k]), category_colour(static_cast<int>(k)), {}, {}, true});
  for (const auto& [run, accs] : by_run) {
    md += fmt::format("| {}", folds && fold_of[run] >= 0 ? fold_of[run] : run);
    for (std::size_t k = 0; k < methods.size(); ++k) {
      const auto it = accs.find(methods[k]);
      md += it == accs.end() ? " | –" : fmt::format(" | {:.2f}", it->second);
      if (it != accs.end()) {
        series[k].x.push_back(folds && fold_of[run] >= 0 ? fold_of[run] : run);
        series[k].y.push_back(it->second);
      }
    }
    md += " |\n";
  }
  return {md,
          chart_svg(series, fmt::format("{}: test accuracy by {}", label, folds ? "fold" : "seed"),
                    folds ? "fold" : "seed", "test accuracy %", false, true, false)};
}

// The nested selections of an experiment, one table per selecting method: per condition each
// variant's inner accuracy (mean over runs, on the training subjects' folds: what a choice may
// be made by) and how many runs chose it; then the mean over the conditions.
std::string selection_md(const json& agg) {
  std::map<std::string, std::vector<const json*>> by_method;  // method -> conditions
  for (const auto& c : agg["conditions"])
    for (const auto& [m, x] : c["methods"].items())
      if (x.contains("selection")) by_method[m].push_back(&c);
  std::string out;
  for (const auto& [method, conds] : by_method) {
    const json& first = (*conds.front())["methods"][method]["selection"];
    std::vector<std::string> names;
    for (const auto& v : first["variants"]) names.push_back(v["name"]);
    // A block of fresh seeds (select.first_seed) is named, so that the table says which draws of
    // the seed decided it.
    std::string seeds;
    if (first.contains("inner_seeds") && !first["inner_seeds"].empty())
      seeds = fmt::format(", inner seeds {}–{}", first["inner_seeds"].front().get<int>(),
                          first["inner_seeds"].back().get<int>());
    out += fmt::format(
        "\n{}: inner {} % of each variant ({} subject-grouped folds of each run's training "
        "subjects{}, mean over the runs; in brackets, the runs that chose it):\n\n| condition |",
        method_title(method), first.value("criterion", std::string("accuracy")),
        first["folds"].get<int>(), seeds);
    for (const auto& n : names) out += " " + n + " |";
    out += "\n|---|";
    for (std::size_t i = 0; i < names.size(); ++i) out += "---|";
    out += "\n";
    std::vector<double> sum(names.size(), 0);
    int rows = 0;
    for (const json* c : conds) {
      const json& sel = (*c)["methods"][method]["selection"];
      std::vector<std::string> got;
      for (const auto& v : sel["variants"]) got.push_back(v["name"]);
      if (got != names) continue;  // another list of variants: not comparable in one table
      out += "| " + (*c)["label"].get<std::string>() + " |";
      for (std::size_t i = 0; i < names.size(); ++i) {
        const json& v = sel["variants"][i];
        const double a = v["inner_accuracy"]["mean"].get<double>();
        sum[i] += a;
        out += fmt::format(" {:.1f} ({}) |", 100 * a, v["chosen"].get<int>());
      }
      out += "\n";
      ++rows;
    }
    if (rows > 1) {
      out += "| mean of the conditions |";
      for (double x : sum) out += fmt::format(" {:.1f} |", 100 * x / rows);
      out += "\n";
    }
  }
  return out;
}

// Online recognition (stream-loso conditions): per condition and method the segmentation
// metrics of the temporal action segmentation literature, mean ± std over the folds.
std::string stream_md(const json& agg) {
  std::string rows;
  for (const auto& c : agg["conditions"])
    for (const auto& m : methods_present(c)) {
      const json& x = c["methods"][m];
      if (!x.contains("stream")) continue;
      const json& st = x["stream"];
      auto num = [&](const char* key, const char* format) {
        const json& v = st[key];
        if (v["n"].get<int>() == 0) return std::string("–");
        if (v["n"].get<int>() == 1)
          return fmt::format(fmt::runtime(format), v["mean"].get<double>());
        return fmt::format(fmt::runtime(format), v["mean"].get<double>()) + " ± " +
               fmt::format(fmt::runtime(format), v["std"].get<double>());
      };
      rows += fmt::format(
          "| {}{} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} / {} | {} |\n",
          c["label"].get<std::string>(), st["synthetic"].get<bool>() ? " (synthetic)" : "",
          method_title(m), x["runs"].get<int>(), pct(st["frame_accuracy"]),
          pct(st["segment_frame_accuracy"]), num("f1_10", "{:.1f}"), num("f1_25", "{:.1f}"),
          num("f1_50", "{:.1f}"), num("edit", "{:.1f}"), num("delay_median", "{:.0f}"),
          st["missed"].get<long>(), st["actions"].get<long>(), num("ms_per_frame", "{:.2f}"));
    }
  if (rows.empty()) return "";
  return "\nOnline recognition (mean ± std over the folds; frames of no action count as a class, "
         "\"none\"; F1 at IoU 0.10 / 0.25 / 0.50 and the edit score over the actions; the delay "
         "is the median number of frames from an action's start to its first correctly decided "
         "frame, and an action never decided inside its span is missed; docs/STREAMING.md):\n\n"
         "| condition | method | runs | frames right % (as decided) | frames right % (closed "
         "segments) | F1@10 | F1@25 | F1@50 | edit | delay (frames) | missed / actions | ms a "
         "frame "
         "|\n|---|---|---|---|---|---|---|---|---|---|---|---|\n" +
         rows;
}

std::string md_to_html_table(const std::string& md) {
  // The Markdown tables written here are simple: rows of cells between pipes.
  std::string html;
  bool open = false, header = true;
  std::size_t start = 0;
  while (start < md.size()) {
    std::size_t end = md.find('\n', start);
    if (end == std::string::npos) end = md.size();
    const std::string line = md.substr(start, end - start);
    start = end + 1;
    if (line.rfind("|", 0) != 0) {
      if (open) html += "</table>\n", open = false;
      if (!line.empty()) {
        std::string t = line;
        if (t.size() > 4 && t.rfind("**", 0) == 0) {
          const auto close = t.find("**", 2);
          t = "<b>" + html_escape(t.substr(2, close - 2)) + "</b>" +
              html_escape(t.substr(close + 2));
        } else {
          t = html_escape(t);
        }
        html += "<p>" + t + "</p>\n";
      }
      header = true;
      continue;
    }
    if (line.find("---") != std::string::npos) continue;
    if (!open) html += "<table>\n", open = true;
    html += "<tr>";
    std::size_t p = 1;
    while (p < line.size()) {
      const std::size_t q = line.find('|', p);
      if (q == std::string::npos) break;
      std::string cell = line.substr(p, q - p);
      cell.erase(0, cell.find_first_not_of(' '));
      cell.erase(cell.find_last_not_of(' ') + 1);
      html += header ? "<th>" + html_escape(cell) + "</th>" : "<td>" + html_escape(cell) + "</td>";
      p = q + 1;
    }
    html += "</tr>\n";
    header = false;
  }
  if (open) html += "</table>\n";
  return html;
}

// The baselines beside the accuracies they must reach (the experiment's baseline_reference).
std::string baseline_reference_rows(const json& agg) {
  std::string s;
  const json& ref = agg.value("baseline_reference", json::object());
  for (const auto& c : agg["conditions"]) {
    const std::string label = c["label"];
    if (!ref.contains(label)) continue;
    std::string row = fmt::format("| {} | {} |", label, c["protocol"].get<std::string>());
    for (const char* m : {"dtw-1nn", "linear"}) {
      const bool ours = c["methods"].contains(m), theirs = ref[label].contains(m);
      const double a = ours ? 100 * c["methods"][m]["test_accuracy"]["mean"].get<double>() : 0;
      const double r = theirs ? ref[label][m].get<double>() : 0;
      row += fmt::format(" {} | {} | {} |",
                         ours ? fmt::format("{} ({} run{})", pct(c["methods"][m]["test_accuracy"]),
                                            c["methods"][m]["runs"].get<int>(),
                                            c["methods"][m]["runs"].get<int>() == 1 ? "" : "s")
                              : std::string("–"),
                         theirs ? fmt::format("{:.1f}", r) : std::string("–"),
                         ours && theirs
                             ? fmt::format("{:+.1f}{}", a - r, a - r >= -1.5 ? "" : " **below**")
                             : std::string("–"));
    }
    s += row + "\n";
  }
  return s;
}
const char* const kBaselineReferenceHeader =
    "| condition | protocol | DTW 1-NN % | reference | difference | linear % | reference | "
    "difference |\n|---|---|---|---|---|---|---|---|\n";

std::string reference_md(const json& agg) {
  const json& ref = agg["reference"];
  if (!ref.is_object() || ref.empty()) return "";
  std::string s =
      "| condition | source | method | accuracy % | epochs | RT |\n|---|---|---|---|---|---|\n";
  const std::size_t header = s.size();
  for (const auto& [cond, r] : ref.items())
    for (const auto& [method, v] : r.items()) {
      if (method == "source") continue;
      s += fmt::format(
          "| {} | {} | {} | {} | {} | {} |\n", cond, r.value("source", ""), method,
          v.contains("accuracy") ? fmt::format("{:.2f}", v["accuracy"].get<double>()) : "–",
          v.contains("epochs") ? fmt::format("{}", v["epochs"].get<int>()) : "–",
          v.contains("rt") ? fmt::format("{:.2f}", v["rt"].get<double>()) : "–");
    }
  return s.size() > header ? s : "";
}

// The pyramid's test accuracy minus another method's, run by run (the same split), over the runs
// both have: the standard error of their differences in points over the runs (the mean is the
// difference of the means), and the runs where the pyramid is ahead, level and behind. Fewer than
// two common runs: no standard error.
struct Paired {
  int runs = 0, ahead = 0, level = 0, behind = 0;
  double se = 0;
};
Paired paired_difference(const json& a, const json& b) {
  Paired p;
  if (!a.contains("run_ids") || !b.contains("run_ids")) return p;
  std::map<int, double> theirs;
  for (std::size_t i = 0; i < b["run_ids"].size(); ++i)
    theirs[b["run_ids"][i].get<int>()] = b["test_accuracy"]["values"][i].get<double>();
  std::vector<double> d;
  for (std::size_t i = 0; i < a["run_ids"].size(); ++i) {
    const auto it = theirs.find(a["run_ids"][i].get<int>());
    if (it == theirs.end()) continue;
    d.push_back(100 * (a["test_accuracy"]["values"][i].get<double>() - it->second));
  }
  p.runs = static_cast<int>(d.size());
  for (double x : d) {
    p.ahead += x > 0;
    p.level += x == 0;
    p.behind += x < 0;
  }
  if (p.runs > 1) p.se = mean_std(d)["std"].get<double>() / std::sqrt(p.runs);
  return p;
}

// Per condition of every experiment that ran the pyramid beside a baseline: the pyramid against
// the stronger of DTW 1-NN and linear there (by mean test accuracy), and which is ahead. The
// counts are of conditions (labels), not rows: a condition that two experiments measure (the
// honest experiment's Florence3D loso and florence-loso's) is one, ahead only if ahead in both.
struct Versus {
  std::string rows;
  int ahead = 0, total = 0, honest_ahead = 0, honest_total = 0;
};
Versus versus_baseline(const std::vector<json>& aggs) {
  Versus v;
  std::map<std::string, std::pair<bool, bool>> conditions;  // label: honest, ahead in every row
  for (const auto& agg : aggs)
    for (const auto& c : agg["conditions"]) {
      const json& ms = c["methods"];
      // Streams are compared by their own metrics (stream_md), not by accuracy here.
      if (!ms.contains("pyramid") || c["protocol"] == "stream-loso") continue;
      std::string best;
      for (const char* b : {"dtw-1nn", "linear"})
        if (ms.contains(b) && (best.empty() || ms[b]["test_accuracy"]["mean"].get<double>() >
                                                   ms[best]["test_accuracy"]["mean"].get<double>()))
          best = b;
      if (best.empty()) continue;
      const double a = 100 * ms["pyramid"]["test_accuracy"]["mean"].get<double>();
      const double b = 100 * ms[best]["test_accuracy"]["mean"].get<double>();
      const std::string protocol = c["protocol"];
      const bool honest = protocol.rfind("rand25", 0) != 0;
      const bool ahead = a >= b;
      const auto [at, first] = conditions.try_emplace(c["label"].get<std::string>(), honest, ahead);
      if (!first) at->second.second = at->second.second && ahead;
      const Paired p = paired_difference(ms["pyramid"], ms[best]);
      v.rows += fmt::format(
          "| {} | {} | {}{} | {} | {} | {} | {} | {:+.2f} | {} | {} |\n",
          agg["experiment"].get<std::string>(), c["label"].get<std::string>(), protocol,
          honest ? "" : " (leaking)", runs_text(ms["pyramid"]), test_text(ms["pyramid"]),
          method_title(best), pct(ms[best]["test_accuracy"]), a - b,
          p.runs > 1 ? fmt::format("{:.2f} ({} / {} / {})", p.se, p.ahead, p.level, p.behind)
                     : std::string("–"),
          ahead ? "**pyramid**" : method_title(best));
    }
  for (const auto& [label, state] : conditions) {
    const auto [honest, ahead] = state;
    ++v.total;
    v.ahead += ahead;
    v.honest_total += honest;
    v.honest_ahead += honest && ahead;
  }
  return v;
}
const char* const kVersusHeader =
    "| experiment | condition | protocol | runs | pyramid % | strongest baseline | its % | "
    "difference | paired se (runs ahead / level / behind) | ahead |\n"
    "|---|---|---|---|---|---|---|---|---|---|\n";

}  // namespace

std::string pyramid_architecture_svg() {
  // Boxes left to right: what a sequence goes through in the pyramid architecture.
  struct Box {
    double x, y, w, h;
    const char* line1;
    const char* line2;
    const char* fill;
  };
  const Box boxes[] = {
      {10, 165, 120, 50, "skeleton frames", "T x 3J, metres", "#eeeeee"},
      {160, 165, 130, 50, "heading frame,", "body size (no labels)", "#eeeeee"},
      {320, 30, 150, 50, "hand map", "arms - head, left mirrored", "#cfe3f7"},
      {320, 100, 150, 50, "posture map", "growing grid, <= 200", "#cfe3f7"},
      {320, 230, 150, 50, "motion map", "grid over x(t+2) - x(t-2)", "#cfe3f7"},
      {500, 30, 150, 50, "soft activity", "mean of the two arms", "#dcefd8"},
      {500, 100, 150, 50, "soft activity", "exp(-d^2 / tau) per frame", "#dcefd8"},
      {500, 230, 150, 50, "soft activity", "tau x quantisation error", "#dcefd8"},
      {680, 165, 160, 50, "temporal pyramid", "whole, halves, quarters", "#fbe7c6"},
      {870, 165, 150, 50, "ridge read-out", "C, cut: grouped folds", "#f6d2d2"},
      {500, 335, 150, 50, "paths", "both maps' winners", "#dcefd8"},
      {680, 335, 160, 50, "trajectory layer", "DTW: each class's nearest", "#fbe7c6"},
      {870, 335, 150, 50, "joined", "weight: grouped folds", "#f6d2d2"},
  };
  std::string s =
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"1100\" height=\"470\" "
      "font-family=\"sans-serif\" font-size=\"12\">\n"
      "<text x=\"10\" y=\"18\" font-size=\"14\" font-weight=\"bold\">The pyramid architecture "
      "(docs/MODEL.md): self-organising, growing maps, then one supervised read-out</text>\n";
  for (const Box& b : boxes)
    s += fmt::format(
        "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" rx=\"6\" fill=\"{}\" "
        "stroke=\"#666\"/><text x=\"{}\" y=\"{}\" text-anchor=\"middle\" "
        "font-weight=\"bold\">{}</text><text x=\"{}\" y=\"{}\" text-anchor=\"middle\" "
        "font-size=\"10\">{}</text>\n",
        b.x, b.y, b.w, b.h, b.fill, b.x + b.w / 2, b.y + 21, html_escape(b.line1), b.x + b.w / 2,
        b.y + 37, html_escape(b.line2));
  // Arrowheads drawn as triangles (no marker: the report references nothing, not even itself).
  auto arrow = [&](double x1, double y1, double x2, double y2) {
    const double len = std::hypot(x2 - x1, y2 - y1), ux = (x2 - x1) / len, uy = (y2 - y1) / len;
    const double bx = x2 - 8 * ux, by = y2 - 8 * uy;
    s += fmt::format(
        "<line x1=\"{}\" y1=\"{}\" x2=\"{:.1f}\" y2=\"{:.1f}\" stroke=\"#555\"/><polygon "
        "points=\"{},{} {:.1f},{:.1f} {:.1f},{:.1f}\" fill=\"#555\"/>\n",
        x1, y1, bx, by, x2, y2, bx - 4 * uy, by + 4 * ux, bx + 4 * uy, by - 4 * ux);
  };
  arrow(130, 190, 158, 190);
  arrow(290, 170, 318, 60);  // the hand map: built where each side leads a share
  arrow(290, 180, 318, 130);
  arrow(290, 200, 318, 250);
  arrow(470, 55, 498, 55);
  arrow(470, 125, 498, 125);
  arrow(470, 255, 498, 255);
  arrow(650, 55, 678, 170);
  arrow(650, 125, 678, 180);
  arrow(650, 255, 678, 200);
  arrow(840, 190, 868, 190);
  // The paths: both maps' winners (every second frame), off the motion map's arrow.
  s += "<line x1=\"484\" y1=\"255\" x2=\"484\" y2=\"360\" stroke=\"#555\"/>\n";
  arrow(484, 360, 498, 360);
  arrow(650, 360, 678, 360);
  arrow(840, 360, 868, 360);
  arrow(945, 215, 945, 333);  // the read-out's probabilities, joined to the paths' distances
  arrow(1020, 360, 1090, 360);
  s += "<text x=\"1045\" y=\"350\" text-anchor=\"middle\">action</text>\n"
       "<text x=\"160\" y=\"315\" font-size=\"10\" fill=\"#555\">maps trained on the "
       "training frames alone, no label</text><text x=\"600\" y=\"315\" font-size=\"10\" "
       "fill=\"#555\">7 segments x (posture + motion + hand neurons) values per sequence</text>\n"
       "<text x=\"10\" y=\"420\" font-size=\"11\" fill=\"#555\">An ensemble of seven such "
       "models over seeds, their read-out scores averaged; one trajectory layer for the "
       "ensemble, on the first model's maps, over every second frame.</text>\n"
       "<text x=\"10\" y=\"440\" font-size=\"11\" fill=\"#555\">Where each side leads a "
       "tenth of the training sequences or more (pyramid.hand_map_share, mirror_share; "
       "label-free), the hand map is built and every training sequence</text>\n"
       "<text x=\"10\" y=\"456\" font-size=\"11\" fill=\"#555\">is joined by its mirror "
       "image (left and right swapped) for the maps, the read-out and the paths: on every "
       "Florence3D fold, on no MSRAction3D or UTKinect one.</text>\n"
       "</svg>\n";
  return s;
}

json write_report(const fs::path& dir) {
  const json agg = aggregate_results(dir);
  write_text(dir / "metrics.json", agg.dump(1) + "\n");
  const std::string t4 = table4_md(agg), t3 = table3_md(agg);
  write_text(dir / "table4.md", "# " + agg["experiment"].get<std::string>() +
                                    ": accuracy, epochs, relative time\n\n" + t4);
  write_text(dir / "table4.csv", table4_csv(agg));
  write_text(dir / "table3.md",
             "# " + agg["experiment"].get<std::string>() + ": per-class accuracy\n" + t3);
  write_text(dir / "table3.csv", table3_csv(agg));
  std::string html =
      "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>hgg: " +
      html_escape(agg["experiment"].get<std::string>()) +
      "</title>\n<style>body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 "
      "1em;color:#222}"
      "table{border-collapse:collapse;margin:0.6em 0}td,th{border:1px solid #ccc;padding:2px "
      "8px;text-align:right}"
      "th{background:#f3f3f3}td:first-child,th:first-child{text-align:left}.figs{display:flex;flex-"
      "wrap:wrap;gap:12px;"
      "align-items:flex-start}.note{color:#555;font-size:0.9em}h2{border-bottom:1px solid "
      "#ddd;margin-top:2em}</style>"
      "</head><body>\n";
  html += "<h1>" + html_escape(agg["experiment"].get<std::string>()) + "</h1>\n<p>" +
          html_escape(agg["description"].get<std::string>()) + "</p>\n";
  if (!agg.value("finished", true))
    html += fmt::format(
        "<p style=\"background:#fff3cd;border:1px solid #e0c060;padding:0.5em\"><b>Unfinished "
        "experiment.</b> This directory holds {} finished runs, and the experiment never "
        "completed (interrupted, or a job failed): every number below is over those runs alone. "
        "<code>hgg experiment {} -o DIR --resume</code> completes it.</p>\n",
        agg.value("run_files", 0), html_escape(agg["experiment"].get<std::string>()));
  if (agg.contains("timing"))
    html += fmt::format(
        "<p class=\"note\">Wall time of the run that finished this experiment: {:.0f} s with {} "
        "parallel jobs.</p>\n",
        agg["timing"].value("wall_seconds", 0.0), agg["timing"].value("jobs", 1));
  html +=
      "<p class=\"note\">RT is each architecture's share of GG + SOM training time, as in the "
      "paper's Table 4. "
      "Baselines (DTW 1-NN, a linear SVM on resampled sequences) run on the same splits, each on "
      "the preprocessing that serves it best; the input column says what every method saw.</p>\n";
  html += "<h2>Accuracy</h2>\n" + accuracy_chart(agg) + md_to_html_table(t4);
  const std::string selection = selection_md(agg);
  if (!selection.empty()) html += "<h3>Nested selection</h3>\n" + md_to_html_table(selection);
  const std::string stream = stream_md(agg);
  if (!stream.empty()) html += "<h3>Online recognition</h3>\n" + md_to_html_table(stream);
  const std::string ref = reference_md(agg);
  if (!ref.empty()) html += "<h3>Published numbers for comparison</h3>\n" + md_to_html_table(ref);
  const std::string bar = baseline_reference_rows(agg);
  if (!bar.empty())
    html += "<h3>The baselines against the accuracies they must reach</h3>\n" +
            md_to_html_table(kBaselineReferenceHeader + bar);
  const Versus versus = versus_baseline({agg});
  if (versus.total > 0)
    html += fmt::format(
                "<h3>The pyramid against the strongest baseline</h3>\n<p>Ahead on {} of "
                "{} conditions.</p>\n",
                versus.ahead, versus.total) +
            md_to_html_table(kVersusHeader + versus.rows) + pyramid_architecture_svg();
  for (const auto& c : agg["conditions"]) {
    const std::string label = c["label"];
    html += "<h2>" + html_escape(label) + " (" + html_escape(c["dataset"].get<std::string>()) +
            " " + html_escape(c["subset"].get<std::string>()) + ", " +
            html_escape(c["protocol"].get<std::string>()) + ")</h2>\n";
    if (!c["set"].empty())
      html += "<p class=\"note\">Overrides: " + html_escape(c["set"].dump()) + "</p>\n";
    json one{{"conditions", json::array({c})}};
    html += md_to_html_table(table3_md(one));
    const std::string per_class = per_class_chart(c);
    html += "<div class=\"figs\">\n" + per_class;
    const auto [per_run_md, per_run_svg] = per_run_results(agg, c);
    if (!per_run_md.empty()) {
      html += per_run_svg + "</div>\n<h3>Each run</h3>\n" + md_to_html_table(per_run_md);
      write_text(dir / "figures" / fmt::format("{}-per-run.svg", label), per_run_svg);
    } else {
      html += "</div>\n";
    }
    write_text(dir / "figures" / fmt::format("{}-per-class.svg", label), per_class);
    html += "<h3>Confusion matrices (test, summed over runs)</h3>\n<div class=\"figs\">\n";
    for (const auto& m : methods_present(c)) {
      const json& x = c["methods"][m];
      const auto names = c["class_names"].get<std::vector<std::string>>();
      const std::string svg =
          confusion_svg(x["confusion"].get<std::vector<std::vector<long>>>(), names,
                        fmt::format("{}: {}", method_title(m), pct(x["test_accuracy"]) + " %"));
      write_text(dir / "confusion" / fmt::format("{}-{}.csv", label, m), confusion_csv(c, x));
      write_text(dir / "confusion" / fmt::format("{}-{}.svg", label, m), svg);
      html += svg;
    }
    html += "</div>\n";
    // A section of figures, each also written to figures/STEM.svg; nothing when there are none.
    auto figure_section = [&](const std::string& title,
                              const std::vector<std::pair<std::string, std::string>>& figs) {
      if (figs.empty()) return;
      html += "<h3>" + title + "</h3>\n<div class=\"figs\">\n";
      for (const auto& [stem, svg] : figs) {
        write_text(dir / "figures" / (stem + ".svg"), svg);
        html += svg;
      }
      html += "</div>\n";
    };
    figure_section("Timelines (the first fold's recordings)", stream_timelines(dir, c));
    figure_section("Maps and patterns (run 0)", condition_figures(dir, c));
  }
  html += "</body></html>\n";
  write_text(dir / "report.html", html);
  return agg;
}

std::string results_markdown(const std::vector<fs::path>& dirs) {
  std::string s =
      "# Results\n\nGenerated by `hgg report --markdown` from the results directories of real runs "
      "(`hgg experiment NAME -o DIR`; what each section is made from is kept in "
      "[docs/runs/](runs/) for the sections run since 2026-12-17); no number on this page is typed "
      "by "
      "hand. Each section is one experiment of `experiments/`, run on this machine (2 cores). "
      "Accuracies are test accuracy, mean ± standard deviation over the runs of the protocol; RT "
      "is each architecture's share of GG + SOM training time measured in the same experiment, "
      "as in the paper's Table 4. Training seconds are each job's wall time on a shared machine, "
      "slower when other work ran beside the experiment and on a CPU without AVX-512 (the sections "
      "run on 2026-12-17 ran on one, an AMD EPYC: several times slower than the Intel Xeon of the "
      "others): compare them within one section, and see [PERFORMANCE.md](PERFORMANCE.md) for "
      "speed.\n\n"
      "**Protocols.** `rand25` and `rand25-cv10` are the paper's: random splits in which every "
      "subject is on both sides (*subject-leaking*). `cs`, `cs-all` and `loso` keep each subject "
      "on one side (*honest*). See [EXPERIMENTS.md](EXPERIMENTS.md).\n";
  std::vector<json> aggs;
  for (const auto& d : dirs) aggs.push_back(aggregate_results(d));
  std::string bar;
  for (const auto& agg : aggs) bar += baseline_reference_rows(agg);
  if (!bar.empty())
    s += "\n## The bar: the baselines against the reference\n\n"
         "The strongest simple recipes, measured outside hgg on the same data and protocols "
         "(issue 12: DTW 1-NN on the heading frame, normalised by n + m, no band; a linear SVM on "
         "16 resampled frames, C by inner cross-validation), beside hgg's own baselines on the "
         "same runs. Each must be within 1.5 points of its reference or above it. Every "
         "baseline's input is in the tables below.\n\n" +
         std::string(kBaselineReferenceHeader) + bar;
  const Versus versus = versus_baseline(aggs);
  if (versus.total > 0)
    s += fmt::format(
             "\n## The pyramid against the strongest baseline\n\n"
             "Per condition, the pyramid architecture (docs/MODEL.md) against the stronger of "
             "DTW 1-NN and linear in the same experiment, on the same splits (mean ± std of test "
             "accuracy over the protocol's runs; the difference of the means, and the standard "
             "error of the run-by-run differences, with the runs where the pyramid is ahead, "
             "level and behind). Ahead on **{} of {}** honest conditions{}.\n\n"
             "![The pyramid architecture](pyramid-architecture.svg)\n\n",
             versus.honest_ahead, versus.honest_total,
             versus.total > versus.honest_total
                 ? fmt::format(", and on {} of {} subject-leaking ones",
                               versus.ahead - versus.honest_ahead,
                               versus.total - versus.honest_total)
                 : "") +
         kVersusHeader + versus.rows;
  for (const auto& agg : aggs) {
    s += "\n## " + agg["experiment"].get<std::string>() + "\n\n" +
         agg["description"].get<std::string>() + "\n\n";
    if (!agg.value("finished", true))
      s += fmt::format(
          "**Unfinished**: {} runs, and the experiment never completed; the numbers are over "
          "those runs alone.\n\n",
          agg.value("run_files", 0));
    std::set<std::string> protocols;
    for (const auto& c : agg["conditions"]) protocols.insert(c["protocol"].get<std::string>());
    for (const auto& p : protocols)
      s += fmt::format("- `{}`: {}\n", p,
                       p.rfind("rand25", 0) == 0 ? "subject-leaking, as in the paper"
                       : p == "stream-loso"
                           ? "honest: each subject's recordings streamed, frame by frame, to a "
                             "model of the other subjects (test accuracy is frame-wise)"
                           : "honest (no subject on both sides)");
    if (agg.contains("timing"))
      s += fmt::format("- wall time on this machine: {:.0f} s ({} jobs, {} at a time{})\n",
                       agg["timing"].value("wall_seconds", 0.0),
                       agg["timing"].value("job_count", 0), agg["timing"].value("jobs", 1),
                       agg["timing"].value("skipped", 0) > 0
                           ? fmt::format("; the last run only, {} jobs were finished by an "
                                         "earlier, interrupted one",
                                         agg["timing"].value("skipped", 0))
                           : "");
    s += fmt::format("\n{}", table4_md(agg));
    s += selection_md(agg);
    s += stream_md(agg);
    const std::string ref = reference_md(agg);
    if (!ref.empty())
      s += "\nPublished numbers for comparison (from [PROTOCOLS.md](PROTOCOLS.md) §3):\n\n" + ref;
  }
  s += R"(
## Why our numbers differ from the paper's

- **Subjects leak in the paper's splits.** Under rand25 every test subject also trains the model, so
  a method can recognise the person as much as the action. Honest protocols score lower for every
  method, GG, SOM and baselines alike; compare each experiment's rows with the honest ones.
- **The author's implementation chose MSR attention joints from the true label.** hgg's attention
  never looks at a label (DEVIATIONS.md #5), and the paper experiments here run without attention.
- **The author's K_max saw the test set.** hgg computes the ordered vectors' length from training
  sequences only (DEVIATIONS.md #9).
- **Other departures** (the MSR ego frame, the layer-2 activity width, when the labeller trains) are
  listed with their reasons in [DEVIATIONS.md](DEVIATIONS.md); each can be switched back with
  `--set` to measure what it is worth.
- **The baselines say where the architecture stands.** DTW 1-NN and a linear SVM run on the same
  splits at full strength, on the heading-aligned frame that serves them best (the input column);
  the rows where GG and SOM run on that frame too say what the frame is worth to them, and the
  rest of the gap is the architecture's.
)";
  return s;
}

namespace {

// A page split at its "## " headings: the text before the first, then (title, text) in order,
// each text starting at its heading.
struct MarkdownSections {
  std::string preamble;
  std::vector<std::pair<std::string, std::string>> sections;
};
MarkdownSections split_sections(const std::string& md) {
  MarkdownSections out;
  std::size_t at = 0;
  auto heading_at = [&](std::size_t from) {
    for (std::size_t i = from; i < md.size(); i = md.find('\n', i) + 1) {
      if (md.compare(i, 3, "## ") == 0) return i;
      if (md.find('\n', i) == std::string::npos) break;
    }
    return std::string::npos;
  };
  std::size_t first = heading_at(0);
  out.preamble = md.substr(0, first);
  at = first;
  while (at != std::string::npos) {
    const std::size_t eol = md.find('\n', at);
    const std::string title = md.substr(at + 3, eol == std::string::npos ? eol : eol - at - 3);
    const std::size_t next = eol == std::string::npos ? eol : heading_at(eol + 1);
    out.sections.emplace_back(title, md.substr(at, next == std::string::npos ? next : next - at));
    at = next;
  }
  return out;
}

constexpr const char* kBarTitle = "The bar: the baselines against the reference";
constexpr const char* kVersusTitle = "The pyramid against the strongest baseline";
constexpr const char* kWhyTitle = "Why our numbers differ from the paper's";

// The experiments a versus table's rows name (its first column).
std::set<std::string> versus_sources(const std::string& section) {
  std::set<std::string> out;
  std::size_t i = 0;
  bool past_rule = false;
  while (i < section.size()) {
    const std::size_t eol = std::min(section.find('\n', i), section.size());
    const std::string line = section.substr(i, eol - i);
    if (line.rfind("|---", 0) == 0)
      past_rule = true;
    else if (past_rule && line.rfind("| ", 0) == 0)
      out.insert(line.substr(2, line.find(" |", 2) - 2));
    else if (past_rule && line.empty() && !out.empty())
      break;
    i = eol + 1;
  }
  return out;
}

}  // namespace

std::string update_results_markdown(const std::string& existing, const std::string& source,
                                    const std::vector<fs::path>& dirs) {
  const MarkdownSections old = split_sections(existing);
  if (old.sections.empty())
    throw std::invalid_argument(fmt::format(
        "{}: no '## ' sections to update (not a page hgg report --markdown wrote?)", source));
  const MarkdownSections fresh = split_sections(results_markdown(dirs));
  std::map<std::string, std::string> given;
  std::set<std::string> given_experiments;
  for (const auto& [title, text] : fresh.sections) {
    given[title] = text;
    if (title != kBarTitle && title != kVersusTitle && title != kWhyTitle)
      given_experiments.insert(title);
  }
  std::set<std::string> versus_old;
  for (const auto& [title, text] : old.sections)
    if (title == kVersusTitle) versus_old = versus_sources(text);
  bool versus_touched = given.count(kVersusTitle) > 0;
  for (const auto& e : versus_old) versus_touched = versus_touched || given_experiments.count(e);
  if (versus_touched)
    for (const auto& e : versus_old)
      if (!given_experiments.count(e))
        throw std::invalid_argument(fmt::format(
            "{}: its table of the pyramid against the strongest baseline has rows of "
            "experiment '{}', which is not among the directories given: give its results "
            "directory too, or regenerate the page without --update",
            source, e));

  std::string out = fresh.preamble;
  std::set<std::string> placed;
  auto place = [&](const std::string& title, const std::string& text) {
    out += text;
    placed.insert(title);
  };
  // The summaries first, as results_markdown orders them.
  for (const char* summary : {kBarTitle, kVersusTitle}) {
    const bool versus = std::string(summary) == kVersusTitle;
    if (given.count(summary)) {
      place(summary, given[summary]);
      continue;
    }
    if (versus && versus_touched) continue;  // its experiments no longer have rows for it
    for (const auto& [title, text] : old.sections)
      if (title == summary) place(title, text);
  }
  // Experiments in the page's order, each given one in its old place, then the new ones.
  for (const auto& [title, text] : old.sections) {
    if (title == kBarTitle || title == kVersusTitle || title == kWhyTitle) continue;
    if (given_experiments.count(title))
      place(title, given[title]);
    else if (!placed.count(title))
      place(title, text);
  }
  for (const auto& [title, text] : fresh.sections)
    if (given_experiments.count(title) && !placed.count(title)) place(title, text);
  if (given.count(kWhyTitle)) place(kWhyTitle, given[kWhyTitle]);
  // Every section ends with a blank line before the next heading.
  return out;
}

}  // namespace hgg
