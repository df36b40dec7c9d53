// EvalReport node: writes report.html, eval.csv and eval.json of the folded evaluation rows
// (issue 8; Loubet & Neyret 2017, Fig. 12 image-space occlusion error, Fig. 13/14 comparisons).
// Algorithm: report_html.hpp.
#pragma once
#include "eval/report_html.hpp"
#include "lodgraph/node.hpp"

namespace lodgraph {
NodeType makeEvalReportNodeType();
}
