// EvalReportRow node: appends one (level, method) row of CompareRenders metrics, byte size and
// image paths to the evaluation rows folded along the LoD repeat block (issue 8; Loubet & Neyret
// 2017, Fig. 12). Conventions: report_html.hpp.
#pragma once
#include "eval/report_html.hpp"
#include "lodgraph/node.hpp"

namespace lodgraph {
NodeType makeEvalReportRowNodeType();
}
