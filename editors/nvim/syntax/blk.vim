" Syntax highlighting for blk models.
if exists("b:current_syntax")
  finish
endif

syntax keyword blkItem use const block native sim dispersion
syntax keyword blkStatement param in out let state der
syntax keyword blkConditional if then else
syntax keyword blkOperatorWord and or not for when every as from
syntax keyword blkBoolean true false
syntax match blkNumber "\<\d[0-9_]*\(\.\d[0-9_]*\)\=\([eE][+-]\=\d\+\)\=\>"
syntax match blkWarn "\<warn\ze\s\+when\>"
syntax match blkType "\<\(scalar\|bool\|quat\|vec\d\+\|mat\d\+\(x\d\+\)\=\)\>"
syntax region blkString start=+"+ skip=+\\.+ end=+"+ oneline
syntax match blkBlockName "\<\u\w*\>"
" Units (as the VS Code grammar scopes them): after a number or a closing bracket (`3 m/s`,
" `[1, 2] m`; not a keyword), inside a type's `<...>` (`vec3<m/s>`) and after a
" declaration's colon (`param g: m/s^2`).
let s:name = '[A-Za-z_\u00b5\u00b0\u03a9][A-Za-z0-9_]*'
let s:exp = '\%(\^\%(-\=\d\+\%(\.\d\+\)\=\|(-\=\d\+\%(/\d\+\)\=)\)\)\='
let s:atom = '\%(' . s:name . '\|([^()]*)\)'
let s:unit = s:name . s:exp . '\%([*/]' . s:atom . s:exp . '\)*'
let s:typeunit = '\%(' . s:name . '\|1\|([^()]*)\)' . s:exp . '\%([*/]' . s:atom . s:exp . '\)*'
let s:keyword = '\%(if\|then\|else\|for\|when\|every\|as\|from\|and\|or\|not\|in\|true\|false\|warn\)\>'
execute 'syntax match blkUnit "\%(\<\d[0-9_.]*\%([eE][+-]\=\d\+\)\=\s\+\|\]\s*\)\@<=\%(' . s:keyword . '\)\@!' . s:unit . '"'
execute 'syntax match blkUnit "\%(\<\%(vec\d\+\|mat\d\+\%(x\d\+\)\=\|quat\|scalar\)<\s*\)\@<=' . s:typeunit . '\ze\s*>"'
execute 'syntax match blkUnit "\%(\<\%(param\|in\|out\|let\|state\)\s\+\k\+\s*:\s*\)\@<=\%(\%(scalar\|bool\|quat\|vec\d\+\|mat\d\+\)\>\)\@!' . s:typeunit . '"'
syntax keyword blkTodo TODO FIXME XXX contained
syntax match blkComment "//.*$" contains=blkTodo
syntax match blkDoc "///.*$"
syntax match blkDoc "//!.*$"
syntax region blkBlockComment start="/\*" end="\*/" contains=blkBlockComment,blkTodo

highlight default link blkItem Keyword
highlight default link blkStatement Statement
highlight default link blkConditional Conditional
highlight default link blkOperatorWord Operator
highlight default link blkBoolean Boolean
highlight default link blkNumber Number
highlight default link blkWarn Statement
highlight default link blkType Type
highlight default link blkUnit Special
highlight default link blkString String
highlight default link blkBlockName Type
highlight default link blkTodo Todo
highlight default link blkComment Comment
highlight default link blkBlockComment Comment
highlight default link blkDoc SpecialComment

let b:current_syntax = "blk"
