#!/usr/bin/env bash
# Mutation testing of the core modules with cargo-mutants (cargo install
# cargo-mutants). Each module runs against the tests that exercise it, so a
# module takes minutes, not the whole suite per mutant. Usage:
#   tools/mutants.sh            # every module below
#   tools/mutants.sh pov cost   # the named ones
#   SHARD=0/6 tools/mutants.sh edit   # one mutant in six (cargo mutants --shard)
#   SHARD=0/8 SHARDING=round-robin tools/mutants.sh db   # every eighth: a sample
#   ITERATE=1 tools/mutants.sh eq6    # skip the mutants an earlier run caught (--iterate)
# Results: mutants.out/<module>/ (caught.txt, missed.txt, timeout.txt, unviable.txt).
set -euo pipefail
cd "$(dirname "$0")/.."
git diff --quiet || { echo "the tree has changes: commit or stash them first (mutants run in place)"; exit 1; }
cargo test --no-run --quiet  # the baseline build each mutant starts from

# module  file  test targets  test filter (substrings of test names, integration and unit).
# Targets: `it` (the integration binary) or `lib,it` (and the unit tests);
# only those are built for each mutant, so `it` alone skips compiling the
# library a second time with its unit tests.
MODULES=(
  "pov        src/study/pov.rs                   lib,it eq1_ corpus_generate_stats_and_pov bad_ratings study::"
  "cost       src/synth/cost.rs                  lib,it synthesis:: synth::cost"
  "search     src/synth/search.rs                it     synthesis::search synthesis::the_search"
  "exact      src/synth/exact.rs                 lib,it synth::exact synthesis::the_exact_search"
  "omv        src/metric/omv.rs                  lib,it facepem:: metric::"
  "split      src/metric/split.rs                lib,it facepem:: metric::"
  "timit      src/phoneme/formats/timit.rs       lib,it alignment:: phoneme::"
  "htk        src/phoneme/formats/htk.rs         lib,it alignment:: phoneme::"
  "textgrid   src/phoneme/formats/textgrid.rs    it     alignment:: reliability::inputs"
  "eq6        src/synth/eq6.rs                   it     synthesis::"
  "blend      src/synth/blend.rs                 it     fidelity:: synthesis::"
  "db         src/synth/db.rs                    it     synthesis:: fidelity::"
  "cache      src/synth/cache.rs                 lib,it synth::cache synthesis::a_stale reliability::a_damaged fuzz::motion_database cli::"
  "slab       src/synth/slab.rs                  lib,it synth::slab synthesis::a_stale"
  "regions    src/regions.rs                     it     metric::"
  "lds        src/lds.rs                         it     metric::"
  "regress    src/metric/regress.rs              it     metric::"
  # train without the staleness test, which fails on any change to training output without saying what is right.
  "train      src/metric/train.rs                lib,it facepem:: metric:: plsr:: --skip the_shipped_model_is_what"
  "c3d        src/mocap/c3d.rs                   it     c3d_files:: formats:: c3d_interop:: bad_input:: reliability::"
  "preprocess src/preprocess/mod.rs              it     preprocess:: bad_input::"
  "import     src/corpus/import.rs               it     byo::"
  "infer      src/layout/infer.rs                lib,it byo::"
  "lines      src/input.rs                       lib,it byo:: bad_input:: reliability:: formats::"
  "edit       src/edit/mod.rs                    lib,it edit::scaling edit::a_ edit::copying edit::amplifying edit::the_cue edit::cli::"
  "amplify    src/edit/amplify.rs                it     edit::amplifying edit::the_cue edit::cli::the_example"
  "envelope   src/edit/envelope.rs               lib,it edit::envelope edit::scaling edit::a_"
  "warp       src/edit/warp.rs                   lib,it edit::warp edit::copying"
  "ops        src/edit/ops.rs                    it     edit::cli:: edit::the_cue"
  "serve      src/edit/serve.rs                  it     edit::page"
  "features   src/metric/features.rs             lib,it facepem:: metric:: edit::the_cue"
  "order      src/study/order.rs                 it     study::stimuli study::an_export"
  "plan       src/study/plan.rs                  it     study::a_bad study::the_papers study::stimuli"
  "responses  src/study/responses.rs             it     study::serve study::page"
  "studyserve src/study/serve.rs                 it     study::serve study::page"
  "export     src/study/export.rs                lib,it study::an_export study::stimuli study::a_bad"
  "sight      src/corpus/sight.rs                it     study::analysis::sight study::a_rehearsal"
  "simulate   src/study/simulate.rs              lib,it study::a_rehearsal"
)

want=("$@")
for entry in "${MODULES[@]}"; do
  read -r name file targets filters <<<"$entry"
  if [ ${#want[@]} -gt 0 ] && [[ ! " ${want[*]} " == *" $name "* ]]; then continue; fi
  start=$(date +%s)
  # shellcheck disable=SC2086
  mkdir -p "mutants.out/$name"
  # In place: each mutant reuses the tree's test build (20–45 s a mutant on
  # 2 cores, against minutes in a copied tree). The tree must be clean and left
  # alone while it runs; cargo-mutants puts each file back after its mutant.
  cargo mutants --in-place --file "$file" --output "mutants.out/$name" --timeout 300 ${SHARD:+--shard "$SHARD"} ${SHARDING:+--sharding "$SHARDING"} \
    $(for t in ${targets//,/ }; do [ "$t" = lib ] && echo "--cargo-arg=--lib" || echo "--cargo-arg=--test=$t"; done) \
    ${ITERATE:+--iterate} -- -- $filters >/dev/null 2>&1 || true
  dir="mutants.out/$name/mutants.out"
  count() { [ -f "$dir/$1" ] && wc -l <"$dir/$1" || echo 0; }
  caught=$(count caught.txt); missed=$(count missed.txt); timeout=$(count timeout.txt); unviable=$(count unviable.txt)
  viable=$((caught + missed + timeout))
  score=$([ "$viable" -gt 0 ] && echo "scale=1; 100 * ($caught + $timeout) / $viable" | bc || echo "-")
  echo "$name ($file): $viable viable mutants, $caught caught, $missed missed, $timeout timeouts, $unviable unviable; score $score%; $(( $(date +%s) - start )) s"
done
