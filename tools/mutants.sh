#!/usr/bin/env bash
# Mutation testing of the core modules with cargo-mutants (cargo install
# cargo-mutants). Each module runs against the tests that exercise it, so a
# module takes minutes, not the whole suite per mutant. Usage:
#   tools/mutants.sh            # every module below
#   tools/mutants.sh pov cost   # the named ones
#   SHARD=0/6 tools/mutants.sh edit   # one mutant in six (cargo mutants --shard)
# Results: mutants.out/<module>/ (caught.txt, missed.txt, timeout.txt, unviable.txt).
set -euo pipefail
cd "$(dirname "$0")/.."
git diff --quiet || { echo "the tree has changes: commit or stash them first (mutants run in place)"; exit 1; }
cargo test --no-run --quiet  # the baseline build each mutant starts from

# module  file  test filter (substrings of test names, integration and unit)
MODULES=(
  "pov      src/study/pov.rs          eq1_ corpus_generate_stats_and_pov bad_ratings study::"
  "cost     src/synth/cost.rs         synthesis:: synth::cost"
  "search   src/synth/search.rs       synthesis::search synthesis::the_search"
  "exact    src/synth/exact.rs        synth::exact synthesis::the_exact_search"
  "omv      src/metric/omv.rs         facepem:: metric::"
  "split    src/metric/split.rs       facepem:: metric::"
  "timit    src/phoneme/formats/timit.rs alignment:: phoneme::"
  "htk      src/phoneme/formats/htk.rs   alignment:: phoneme::"
  "textgrid src/phoneme/formats/textgrid.rs alignment:: reliability::inputs"
  "eq6      src/synth/eq6.rs          synthesis::"
  "blend    src/synth/blend.rs        fidelity:: synthesis::"
  "db       src/synth/db.rs           synthesis:: fidelity::"
  "cache    src/synth/cache.rs        synth::cache synthesis::a_stale reliability::a_damaged fuzz::motion_database cli::"
  "slab     src/synth/slab.rs         synth::slab synthesis::a_stale"
  "regions  src/regions.rs            facepem:: metric::"
  "lds      src/lds.rs                facepem:: metric::"
  "regress  src/metric/regress.rs     facepem:: metric::"
  "train    src/metric/train.rs       facepem:: metric:: plsr::"
  "c3d      src/mocap/c3d.rs          formats:: c3d_interop:: bad_input:: reliability::"
  "preprocess src/preprocess/mod.rs   preprocess:: bad_input::"
  "import   src/corpus/import.rs      byo::"
  "infer    src/layout/infer.rs       byo::"
  "lines    src/input.rs              byo:: bad_input:: reliability:: formats::"
  "edit     src/edit/mod.rs           edit::scaling edit::a_ edit::copying edit::amplifying edit::the_cue edit::cli::"
  "amplify  src/edit/amplify.rs       edit::amplifying edit::the_cue edit::cli::the_example"
  "envelope src/edit/envelope.rs      edit::envelope edit::scaling edit::a_"
  "warp     src/edit/warp.rs          edit::warp edit::copying"
  "ops      src/edit/ops.rs           edit::cli:: edit::the_cue"
  "serve    src/edit/serve.rs         edit::page"
  "features src/metric/features.rs    facepem:: metric:: edit::the_cue"
  "order    src/study/order.rs        study::stimuli study::an_export"
  "plan     src/study/plan.rs         study::a_bad study::the_papers study::stimuli"
  "responses src/study/responses.rs   study::serve study::page"
  "studyserve src/study/serve.rs      study::serve study::page"
  "export   src/study/export.rs       study::an_export study::stimuli study::a_bad"
  "sight    src/corpus/sight.rs       study::analysis::sight study::a_rehearsal"
  "simulate src/study/simulate.rs     study::a_rehearsal"
)

want=("$@")
for entry in "${MODULES[@]}"; do
  read -r name file filters <<<"$entry"
  if [ ${#want[@]} -gt 0 ] && [[ ! " ${want[*]} " == *" $name "* ]]; then continue; fi
  start=$(date +%s)
  # shellcheck disable=SC2086
  mkdir -p "mutants.out/$name"
  # In place: each mutant reuses the tree's test build (~10 s a mutant on 2
  # cores, against minutes in a copied tree). The tree must be clean and left
  # alone while it runs; cargo-mutants puts each file back after its mutant.
  cargo mutants --in-place --file "$file" --output "mutants.out/$name" --timeout 300 ${SHARD:+--shard "$SHARD"} \
    -- --lib --test it -- $filters >/dev/null 2>&1 || true
  dir="mutants.out/$name/mutants.out"
  count() { [ -f "$dir/$1" ] && wc -l <"$dir/$1" || echo 0; }
  caught=$(count caught.txt); missed=$(count missed.txt); timeout=$(count timeout.txt); unviable=$(count unviable.txt)
  viable=$((caught + missed + timeout))
  score=$([ "$viable" -gt 0 ] && echo "scale=1; 100 * ($caught + $timeout) / $viable" | bc || echo "-")
  echo "$name ($file): $viable viable mutants, $caught caught, $missed missed, $timeout timeouts, $unviable unviable; score $score%; $(( $(date +%s) - start )) s"
done
