/** Where a page of a `Page[T]` list ({items, total, limit, offset}) stands in the whole list. */

export interface PageRange {
  /** 1-based number of the first item shown; 0 when the list is empty. */
  first: number;
  /** 1-based number of the last item shown. */
  last: number;
  total: number;
  /** The offset of the previous page, or null on the first page. */
  previous: number | null;
  /** The offset of the next page, or null on the last page. */
  next: number | null;
}

export function pageRange(total: number, limit: number, offset: number): PageRange {
  const size = Math.max(1, Math.floor(limit));
  const start = Math.max(0, Math.floor(offset));
  if (total <= 0) return { first: 0, last: 0, total: 0, previous: null, next: null };
  const last = Math.min(start + size, total);
  return {
    first: Math.min(start + 1, total),
    last,
    total,
    previous: start > 0 ? Math.max(0, start - size) : null,
    next: start + size < total ? start + size : null,
  };
}

/** "Showing 1–50 of 123", "Showing 0 of 0". */
export function describeRange({ first, last, total }: PageRange): string {
  return total === 0 ? "Showing 0 of 0" : `Showing ${first}–${last} of ${total}`;
}
