/**
 * Controls shared by the app's lists: a toolbar holding a debounced SearchBox and
 * FilterSelects, and ListControls (the pager: "Showing 1–50 of 123", previous / next).
 * They hold no list state: the page keeps `q`, the filters and `offset` (in the URL or in
 * useState) and puts them in the list query.
 */
import { type ReactNode, useEffect, useRef, useState } from "react";

import { describeRange, pageRange } from "./paging";

/** "Showing 1–50 of 123" and the previous / next page buttons (hidden when one page holds all). */
export function ListControls(props: {
  total: number;
  limit: number;
  offset: number;
  onOffset: (offset: number) => void;
}) {
  const range = pageRange(props.total, props.limit, props.offset);
  return (
    <nav aria-label="Pages" className="pager">
      <span aria-live="polite">{describeRange(range)}</span>
      {(range.previous !== null || range.next !== null) && (
        <>
          <button
            type="button"
            className="secondary"
            disabled={range.previous === null}
            onClick={() => range.previous !== null && props.onOffset(range.previous)}
          >
            Previous page
          </button>
          <button
            type="button"
            className="secondary"
            disabled={range.next === null}
            onClick={() => range.next !== null && props.onOffset(range.next)}
          >
            Next page
          </button>
        </>
      )}
    </nav>
  );
}

/** The row above a list that holds its search box and filters. */
export function ListToolbar({ label, children }: { label: string; children: ReactNode }) {
  return (
    <div role="search" aria-label={label} className="form toolbar">
      {children}
    </div>
  );
}

/**
 * A search input that calls `onSearch` with the trimmed text once typing has paused for
 * `delayMs` (and at once on Enter). `value` is the search in force (e.g. from the URL); the
 * box follows it when it changes from outside.
 */
export function SearchBox(props: {
  id: string;
  label: string;
  value: string;
  onSearch: (q: string) => void;
  placeholder?: string;
  delayMs?: number;
}) {
  const { value, onSearch, delayMs = 300 } = props;
  const [text, setText] = useState(value);
  const latest = useRef(onSearch);
  latest.current = onSearch;

  useEffect(() => setText(value), [value]);

  useEffect(() => {
    if (text.trim() === value.trim()) return undefined;
    const timer = window.setTimeout(() => latest.current(text.trim()), delayMs);
    return () => window.clearTimeout(timer);
  }, [text, value, delayMs]);

  return (
    <div className="toolbar-field">
      <label htmlFor={props.id}>{props.label}</label>
      <input
        id={props.id}
        type="search"
        value={text}
        placeholder={props.placeholder}
        onChange={(e) => setText(e.target.value)}
        onKeyDown={(e) => {
          if (e.key === "Enter") {
            e.preventDefault();
            if (text.trim() !== value.trim()) onSearch(text.trim());
          }
        }}
      />
    </div>
  );
}

export interface FilterOption {
  value: string;
  label: string;
}

/** A labelled select whose first option ("Any", value "") means no filter. */
export function FilterSelect(props: {
  id: string;
  label: string;
  value: string;
  options: readonly FilterOption[];
  onChange: (value: string) => void;
  anyLabel?: string;
}) {
  return (
    <div className="toolbar-field">
      <label htmlFor={props.id}>{props.label}</label>
      <select id={props.id} value={props.value} onChange={(e) => props.onChange(e.target.value)}>
        <option value="">{props.anyLabel ?? "Any"}</option>
        {props.options.map((o) => (
          <option key={o.value} value={o.value}>
            {o.label}
          </option>
        ))}
      </select>
    </div>
  );
}
